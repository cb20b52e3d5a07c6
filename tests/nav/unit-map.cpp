// Maps of the navigation task: inventory, random and corridor generators, tables.

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <set>
#include <vector>

#include "maskrl/envs/nav/map.hpp"
#include "maskrl/random.hpp"

using namespace maskrl::envs::nav;

namespace {

bool same_map(const Map& a, const Map& b) {
    if (a.kind != b.kind || !(a.robot_cell == b.robot_cell) || a.robot_yaw != b.robot_yaw ||
        !(a.target_cell == b.target_cell) || a.obstacles.size() != b.obstacles.size())
        return false;
    for (std::size_t i = 0; i < a.obstacles.size(); ++i) {
        const Obstacle &p = a.obstacles[i], &q = b.obstacles[i];
        if (p.piece != q.piece || !(p.cell == q.cell) || p.yaw != q.yaw) return false;
    }
    return true;
}

void check_common(const Map& map) {
    std::set<int> pieces, cells;
    for (const Obstacle& o : map.obstacles) {
        CHECK(o.piece >= 0);
        CHECK(o.piece < inventory_size);
        CHECK(o.kind == inventory_kind(o.piece));
        CHECK(o.yaw >= -std::numbers::pi);
        CHECK(o.yaw < std::numbers::pi);
        pieces.insert(o.piece);
        cells.insert(o.cell.index());
        CHECK_FALSE(o.cell == map.robot_cell);
        CHECK_FALSE(o.cell == map.target_cell);
    }
    CHECK(pieces.size() == map.obstacles.size());  // without replacement
    CHECK(cells.size() == map.obstacles.size());   // one thing per cell
    CHECK_FALSE(map.robot_cell == map.target_cell);
    CHECK(map.robot_yaw >= -std::numbers::pi);
    CHECK(map.robot_yaw < std::numbers::pi);
}

}  // namespace

TEST_CASE("nav map: inventory of 25 pieces, five of each kind, and their shapes") {
    std::array<int, obstacle_kind_count> per_kind{};
    for (int p = 0; p < inventory_size; ++p)
        ++per_kind[static_cast<std::size_t>(inventory_kind(p))];
    for (int n : per_kind) CHECK(n == 5);

    struct Case {
        ObstacleKind kind;
        std::size_t shapes;
        double area;
    };
    for (const Case& c : std::vector<Case>{{ObstacleKind::long_box, 1, 0.04},
                                           {ObstacleKind::small_box, 1, 0.01},
                                           {ObstacleKind::large_box, 1, 0.16},
                                           {ObstacleKind::chair, 4, 4 * 0.03 * 0.031},
                                           {ObstacleKind::jar, 1, std::numbers::pi * 0.0025}}) {
        CAPTURE(to_string(c.kind));
        std::vector<Shape> shapes;
        append_shapes({0, c.kind, {3, 3}, 0.4}, shapes);
        CHECK(shapes.size() == c.shapes);
        double area = 0.0;
        for (const Shape& s : shapes)
            area += s.kind == ShapeKind::circle ? std::numbers::pi * s.radius * s.radius
                                                : 4.0 * s.half.x * s.half.y;
        CHECK(area == doctest::Approx(c.area));
    }
    // Chair legs at (+-0.178, 0.170) and (+-0.178, -0.185) from the centre, turned with it.
    std::vector<Shape> legs;
    append_shapes({15, ObstacleKind::chair, {3, 3}, std::numbers::pi / 2}, legs);
    CHECK(legs[0].center.x == doctest::Approx(-0.170));
    CHECK(legs[0].center.y == doctest::Approx(0.178));
}

TEST_CASE("nav map: random maps keep a free path and the target distance in range") {
    const std::vector<Difficulty> difficulties = {{MapKind::random, 10, 10, 10},
                                                  {MapKind::random, 25, 10, 12},
                                                  {MapKind::random, 25, 5, 12},
                                                  {MapKind::random, 0, 1, 1},
                                                  {MapKind::random, 25, 1, 2}};
    for (const Difficulty& d : difficulties) {
        CAPTURE(d.obstacles);
        CAPTURE(d.target_min);
        maskrl::Rng rng(static_cast<std::uint64_t>(d.obstacles * 100 + d.target_min));
        for (int seed = 0; seed < 200; ++seed) {
            const Map map = random_map(d, rng);
            CHECK(map.kind == MapKind::random);
            CHECK(static_cast<int>(map.obstacles.size()) == d.obstacles);
            const int dist = manhattan(map.robot_cell, map.target_cell);
            CHECK(dist >= d.target_min);
            CHECK(dist <= d.target_max);
            CHECK(path_exists(map.blocked_cells(), map.robot_cell, map.target_cell));
            check_common(map);
        }
    }
}

TEST_CASE("nav map: path search is 8-connected over free cells") {
    std::array<bool, Grid::cell_total> blocked{};
    // A row of blocked cells separates; one gap in it reconnects.
    for (int c = 0; c < Grid::size; ++c)
        blocked[static_cast<std::size_t>(Grid::index(c, 3))] = true;
    CHECK_FALSE(path_exists(blocked, {0, 0}, {0, 6}));
    blocked[static_cast<std::size_t>(Grid::index(4, 3))] = false;
    CHECK(path_exists(blocked, {0, 0}, {0, 6}));
    // A diagonal line of blocked cells does not separate: free cells diagonal to each other
    // connect through the corner between two blocked ones.
    std::array<bool, Grid::cell_total> diagonal{};
    for (int c = 0; c < Grid::size; ++c)
        diagonal[static_cast<std::size_t>(Grid::index(c, 6 - c))] = true;
    CHECK(path_exists(diagonal, {0, 0}, {6, 6}));
}

TEST_CASE("nav map: corridor rows leave exactly one free cell, connected to the next") {
    const std::vector<Difficulty> difficulties = {
        {MapKind::corridor, 0, 1, 3}, {MapKind::corridor, 2, 2, 2}, {MapKind::corridor, 4, 3, 3},
        {MapKind::corridor, 6, 4, 4}, {MapKind::corridor, 8, 5, 5}, {MapKind::corridor, 10, 5, 6},
        {MapKind::corridor, 4, 6, 6}};
    for (const Difficulty& d : difficulties) {
        CAPTURE(d.obstacles);
        CAPTURE(d.target_min);
        maskrl::Rng rng(static_cast<std::uint64_t>(7 + d.obstacles + 10 * d.target_max));
        std::set<int> ks;
        for (int seed = 0; seed < 200; ++seed) {
            const Map map = corridor_map(d, rng);
            check_common(map);
            CHECK(map.kind == MapKind::corridor);
            CHECK(map.robot_cell == corridor_start);
            CHECK(map.target_cell.col == 3);
            const int k = corridor_start.row - map.target_cell.row;
            ks.insert(k);
            CHECK(k >= d.target_min);
            CHECK(k <= d.target_max);
            const int rows = std::min(k - 1, d.obstacles / 2);
            CHECK(static_cast<int>(map.obstacles.size()) == 2 * rows);
            CHECK(static_cast<int>(map.obstacles.size()) <= d.obstacles);
            const auto blocked = map.blocked_cells();
            int previous_free = -1;
            for (int i = 0; i < rows; ++i) {
                const int row = corridor_start.row - 1 - i;
                int free_count = 0, free_col = -1;
                for (int col = 2; col <= 4; ++col) {
                    if (!blocked[static_cast<std::size_t>(Grid::index(col, row))]) {
                        ++free_count;
                        free_col = col;
                    }
                }
                CHECK(free_count == 1);
                if (previous_free >= 0) CHECK(std::abs(free_col - previous_free) <= 1);
                previous_free = free_col;
            }
            for (const Obstacle& o : map.obstacles) {
                CHECK(o.cell.col >= 2);
                CHECK(o.cell.col <= 4);
                CHECK(o.cell.row < corridor_start.row);
                CHECK(o.cell.row > map.target_cell.row);
            }
            // With the corridor walls as blocked columns, a path exists.
            auto walled = blocked;
            for (int r = 0; r < Grid::size; ++r)
                for (int c : {0, 1, 5, 6})
                    walled[static_cast<std::size_t>(Grid::index(c, r))] = true;
            CHECK(path_exists(walled, map.robot_cell, map.target_cell));
        }
        CHECK(static_cast<int>(ks.size()) == std::min(d.target_max, 6) - d.target_min + 1);
    }
}

TEST_CASE("nav map: the same seed gives the same map") {
    for (const Difficulty& d :
         {Difficulty{MapKind::random, 25, 10, 12}, Difficulty{MapKind::corridor, 10, 5, 6}}) {
        for (std::uint64_t seed : {0ull, 1ull, 12345ull}) {
            maskrl::Rng a(seed), b(seed), c(seed + 1);
            const Map ma = make_map(d, a), mb = make_map(d, b), mc = make_map(d, c);
            CHECK(same_map(ma, mb));
            CHECK_FALSE(same_map(ma, mc));
        }
    }
    // Fixed expectations guard against silent changes to the generator.
    maskrl::Rng rng(1);
    const Map m = random_map({MapKind::random, 10, 10, 10}, rng);
    CHECK(manhattan(m.robot_cell, m.target_cell) == 10);
    const std::vector<Map> eval_a = evaluation_maps(99), eval_b = evaluation_maps(99);
    REQUIRE(eval_a.size() == 600);
    for (std::size_t i = 0; i < eval_a.size(); ++i) CHECK(same_map(eval_a[i], eval_b[i]));
    CHECK(eval_a[0].difficulty == evaluation_sets[0].difficulty);
    CHECK(eval_a[599].difficulty == evaluation_sets[5].difficulty);
}

TEST_CASE("nav map: curriculum and evaluation tables") {
    long long total = 0;
    for (const CurriculumStage& s : training_curriculum) total += s.steps;
    CHECK(total == training_curriculum_steps);
    CHECK(training_curriculum[0].difficulty == Difficulty{MapKind::random, 10, 10, 10});
    CHECK(training_curriculum[4].difficulty == Difficulty{MapKind::corridor, 10, 5, 6});
    CHECK(training_curriculum[5].difficulty == Difficulty{MapKind::random, 25, 10, 12});
    int episodes = 0;
    for (const EvaluationSet& s : evaluation_sets) episodes += s.episodes;
    CHECK(episodes == 600);
    CHECK(evaluation_sets[5].difficulty == Difficulty{MapKind::random, 25, 5, 12});
}

TEST_CASE("nav map: the world has arena walls, corridor walls and the obstacles' shapes") {
    maskrl::Rng rng(3);
    const Map corridor = corridor_map({MapKind::corridor, 4, 3, 3}, rng);
    const std::vector<Shape> shapes = map_shapes(corridor);
    int segments = 0;
    for (const Shape& s : shapes) segments += s.kind == ShapeKind::segment;
    CHECK(segments == 6);
    const Map random = random_map({MapKind::random, 0, 1, 12}, rng);
    CHECK(map_shapes(random).size() == 4);
}
