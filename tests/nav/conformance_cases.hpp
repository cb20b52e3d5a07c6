#pragma once
// The authors' recorded cases (tests/nav/data/README.md says what the tables hold): a reader
// for their comma-separated files, columns found by name, and the advanced mask's cases, for
// the conformance test of the library (tests/nav/unit-conformance.cpp) and of the exported C
// (tests/export/unit-export-c.cpp).

#include <charconv>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "maskrl/envs/nav/masks.hpp"

namespace maskrl::testing::conformance {

// A file that cannot be checked: missing, empty, a column absent, a cell malformed.
struct CsvError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// A comma-separated file: its header, and each data row with the line it came from.
struct CsvTable {
    std::string path;
    std::vector<std::string> header;
    std::vector<std::vector<std::string>> rows;
    std::vector<int> line_numbers;  // of each row, counting the header as line 1
};

inline std::vector<std::string> split_fields(std::string_view line) {
    std::vector<std::string> fields;
    std::size_t start = 0;
    while (true) {
        const std::size_t comma = line.find(',', start);
        fields.emplace_back(line.substr(start, comma - start));
        if (comma == std::string_view::npos) break;
        start = comma + 1;
    }
    return fields;
}

inline CsvTable read_csv(const std::string& path) {
    CsvTable table;
    table.path = path;
    std::ifstream file(path);
    if (!file.is_open()) throw CsvError("cannot open conformance file " + path);
    std::string line;
    int line_number = 0;
    while (std::getline(file, line)) {
        ++line_number;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) continue;
        if (table.header.empty()) {
            table.header = split_fields(line);
            continue;
        }
        std::vector<std::string> fields = split_fields(line);
        if (fields.size() != table.header.size()) {
            throw CsvError(path + " line " + std::to_string(line_number) + ": " +
                           std::to_string(fields.size()) + " fields, the header has " +
                           std::to_string(table.header.size()));
        }
        table.rows.push_back(std::move(fields));
        table.line_numbers.push_back(line_number);
    }
    if (table.header.empty()) throw CsvError(path + " is empty");
    if (table.rows.empty()) throw CsvError(path + " has a header but no rows");
    return table;
}

// Index of the column called `name`; throws if the file has none.
inline std::size_t column(const CsvTable& table, const std::string& name) {
    for (std::size_t i = 0; i < table.header.size(); ++i)
        if (table.header[i] == name) return i;
    throw CsvError(table.path + " has no column '" + name + "'");
}

// Where a cell is, for messages: "path line N, column 'name'".
inline std::string cell_location(const CsvTable& table, std::size_t row, std::size_t col) {
    return table.path + " line " + std::to_string(table.line_numbers[row]) + ", column '" +
           table.header[col] + "'";
}

// The value at one row and column, parsed as T (float, double, integer); throws if malformed.
template <class T>
T number(const CsvTable& table, std::size_t row, std::size_t col) {
    const std::string& text = table.rows[row][col];
    T value{};
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size())
        throw CsvError(cell_location(table, row, col) + ": '" + text + "' is not a number");
    return value;
}

// A 0/1 value at one row and column; throws on anything else.
inline bool flag(const CsvTable& table, std::size_t row, std::size_t col) {
    const std::string& text = table.rows[row][col];
    if (text != "0" && text != "1")
        throw CsvError(cell_location(table, row, col) + ": '" + text + "' is not 0 or 1");
    return text == "1";
}

inline std::string case_file(const char* env_var, const char* file_name) {
    if (const char* path = std::getenv(env_var); path != nullptr && *path != '\0') return path;
    std::string path = MASKRL_TEST_DATA_DIR;
    path += '/';
    path += file_name;
    return path;
}

/// One row of the advanced mask's cases: the inputs, the latch before, and what the authors'
/// code returned (the mask and the latch after), with the row's line in its file.
struct MaskCase {
    envs::nav::MaskInputs inputs;
    envs::nav::LatchFlags flags_before, flags_after;
    Mask<envs::nav::action_count> expected = Mask<envs::nav::action_count>::none();
    int line = 0;
};

/// Every row of the mask cases in `path`; throws CsvError naming the file, line and column of
/// a malformed cell.
inline std::vector<MaskCase> read_mask_cases(const std::string& path) {
    namespace nav = envs::nav;
    const CsvTable table = read_csv(path);
    std::size_t ds[nav::sonar_count];
    for (int i = 0; i < nav::sonar_count; ++i) ds[i] = column(table, "ds" + std::to_string(i));
    const std::size_t touch_l = column(table, "touch_l"), touch_r = column(table, "touch_r");
    const std::size_t wheel_l = column(table, "wheel_l"), wheel_r = column(table, "wheel_r");
    const std::size_t target_angle = column(table, "target_angle");
    const std::size_t flag_l_before = column(table, "flag_l_before");
    const std::size_t flag_r_before = column(table, "flag_r_before");
    const std::size_t allow[nav::action_count] = {
        column(table, "allow_forward"), column(table, "allow_backward"),
        column(table, "allow_left"), column(table, "allow_right"), column(table, "allow_none")};
    const std::size_t flag_l_after = column(table, "flag_l_after");
    const std::size_t flag_r_after = column(table, "flag_r_after");
    std::vector<MaskCase> cases;
    for (std::size_t row = 0; row < table.rows.size(); ++row) {
        MaskCase c;
        for (int i = 0; i < nav::sonar_count; ++i)
            c.inputs.readings[i] = number<float>(table, row, ds[i]);
        c.inputs.touch_left = flag(table, row, touch_l);
        c.inputs.touch_right = flag(table, row, touch_r);
        c.inputs.wheel_left = number<float>(table, row, wheel_l);
        c.inputs.wheel_right = number<float>(table, row, wheel_r);
        c.inputs.target_angle = number<float>(table, row, target_angle);
        c.flags_before = {.left = flag(table, row, flag_l_before),
                          .right = flag(table, row, flag_r_before)};
        for (int a = 0; a < nav::action_count; ++a) c.expected.set(a, flag(table, row, allow[a]));
        c.flags_after = {.left = flag(table, row, flag_l_after),
                         .right = flag(table, row, flag_r_after)};
        c.line = table.line_numbers[row];
        cases.push_back(c);
    }
    return cases;
}

}  // namespace maskrl::testing::conformance
