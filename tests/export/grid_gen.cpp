// Exports the conv policies of grid_policies.hpp (the harvest study's 10x10 and 24x24 networks,
// with their observation statistics) to C: OUT/grid10.{h,c}, OUT/grid10_q8.{h,c}, OUT/grid24.{h,c}
// and OUT/grid24_q8.{h,c}; and the small ones: OUT/odd_pool.{h,c}, OUT/odd_pool_q8.{h,c},
// OUT/single_layer.{h,c}, OUT/single_raw.{h,c}, OUT/relu_raw_q8.{h,c} and
// OUT/gru_normalized.{h,c}. The build runs it so that tests/export/unit-export-c.cpp can check the exported conv layers, pools and normalisation
// against the library.
//
//     maskrl-export-grid OUT
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include <maskrl/export_c.hpp>

#include "grid_policies.hpp"

int main(int argc, char** argv) try {
    if (argc != 2) {
        std::fprintf(stderr, "usage: maskrl-export-grid OUT\n");
        return 2;
    }
    const std::filesystem::path out(argv[1]);
    std::filesystem::create_directories(out);
    const auto write = [&](const std::string& prefix, const maskrl::ExportedC& c) {
        std::ofstream(out / (prefix + ".h")) << c.header;
        std::ofstream(out / (prefix + ".c")) << c.source;
    };
    const grid_export::GridPolicy pool = grid_export::make_odd_pool();
    write("odd_pool", maskrl::export_c(pool.policy, {.prefix = "odd_pool",
                                                     .observation_normalizer = &pool.normalizer}));
    write("odd_pool_q8",
          maskrl::export_c(pool.policy, {.prefix = "odd_pool_q8",
                                         .weights = maskrl::CWeights::int8,
                                         .observation_normalizer = &pool.normalizer}));
    const grid_export::GridPolicy single = grid_export::make_single_layer();
    write("single_layer",
          maskrl::export_c(single.policy, {.prefix = "single_layer",
                                            .observation_normalizer = &single.normalizer}));
    // the same without its statistics: a finite but huge observation overflows its logits
    write("single_raw", maskrl::export_c(single.policy, {.prefix = "single_raw"}));
    write("relu_raw_q8", maskrl::export_c(grid_export::make_relu_pair(),
                                          {.prefix = "relu_raw_q8",
                                           .weights = maskrl::CWeights::int8}));
    const grid_export::RecurrentPolicy gru = grid_export::make_recurrent();
    write("gru_normalized",
          maskrl::export_c(gru.policy, {.prefix = "gru_normalized",
                                        .observation_normalizer = &gru.normalizer}));
    for (const int map : {10, 24}) {
        const grid_export::GridPolicy g = grid_export::make(map);
        for (const bool int8 : {false, true}) {
            const std::string prefix = "grid" + std::to_string(map) + (int8 ? "_q8" : "");
            const maskrl::ExportedC c = maskrl::export_c(
                g.policy, {.prefix = prefix,
                           .weights = int8 ? maskrl::CWeights::int8 : maskrl::CWeights::float32,
                           .observation_normalizer = &g.normalizer});
            write(prefix, c);
        }
    }
    return 0;
} catch (const std::exception& e) {
    std::fprintf(stderr, "maskrl-export-grid: %s\n", e.what());
    return 1;
}
