// compensate (C++): examples/c/compensate.c with the RAII wrappers of pkcal.hpp.
//
//   compensate_cpp MACHINE.toml MAP.json [refuse|clamp|extrapolate] < targets.csv
//
// Same input and output as the C example (and as `pkcal compensate`): a header of the
// pose and command axes, then one row per target, 17 significant digits.
//
// Build (one line): g++ -Wall -Wextra -Werror -std=c++17 -Iinclude -Iexamples/cpp
//   examples/cpp/compensate.cpp target/release/libpkcal_ffi.a -lpthread -ldl -lm -o compensate_cpp
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "pkcal.hpp"

static std::string read_file(const char *path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(std::string("cannot open ") + path);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

// The numbers of a CSV line; false when a field is not a number.
static bool parse_row(const std::string &line, std::vector<double> &values) {
    values.clear();
    std::size_t start = 0;
    while (start <= line.size()) {
        std::size_t end = line.find(',', start);
        std::string field = line.substr(start, end == std::string::npos ? std::string::npos : end - start);
        std::size_t used = 0;
        try {
            values.push_back(std::stod(field, &used));
        } catch (const std::exception &) {
            return false;
        }
        if (field.find_first_not_of(" \t\r", used) != std::string::npos) return false;
        if (end == std::string::npos) break;
        start = end + 1;
    }
    return true;
}

static int run(int argc, char **argv) {
    std::string policy_name = argc == 4 ? argv[3] : "refuse";
    pkcal_outside policy = policy_name == "clamp"         ? PKCAL_OUTSIDE_CLAMP
                           : policy_name == "extrapolate" ? PKCAL_OUTSIDE_EXTRAPOLATE
                                                          : PKCAL_OUTSIDE_REFUSE;
    const pkcal::Machine machine(read_file(argv[1]));
    const pkcal::Map map(read_file(argv[2]), machine);
    const std::size_t n = machine.commands(), m = machine.poses();
    for (std::size_t i = 0; i < m; i++) std::printf("%s,", std::string(machine.pose_axis(i)).c_str());
    for (std::size_t i = 0; i < n; i++)
        std::printf("%s%s", std::string(machine.command_axis(i)).c_str(), i + 1 < n ? "," : "\n");
    std::vector<double> target, command(n);
    std::string line;
    for (std::size_t number = 1; std::getline(std::cin, line); number++) {
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        bool ok = parse_row(line, target);
        if (!ok && number == 1) continue;  // a header
        if (!ok || target.size() != m) {
            std::fprintf(stderr, "compensate_cpp: stdin:%zu: expected %zu numbers\n", number, m);
            return 1;
        }
        pkcal_status s = map.compensate(target.data(), command.data(), policy);
        if (s != PKCAL_STATUS_OK) {
            std::fprintf(stderr, "compensate_cpp: stdin:%zu: %s\n", number, std::string(pkcal::describe(s)).c_str());
            return 1;
        }
        for (double v : target) std::printf("%.17g,", v);
        for (std::size_t i = 0; i < n; i++) std::printf("%.17g%s", command[i], i + 1 < n ? "," : "\n");
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 3 || argc > 4) {
        std::fprintf(stderr, "usage: %s MACHINE.toml MAP.json [refuse|clamp|extrapolate] < targets.csv\n", argv[0]);
        return 2;
    }
    try {
        return run(argc, argv);
    } catch (const pkcal::Error &e) {
        std::fprintf(stderr, "compensate_cpp: %s (status %d, line %zu)\n", e.what(), static_cast<int>(e.status()),
                     e.line());
    } catch (const std::exception &e) {
        std::fprintf(stderr, "compensate_cpp: %s\n", e.what());
    }
    return 1;
}
