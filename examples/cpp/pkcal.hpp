// pkcal.hpp: RAII wrappers of pkcal's C interface (include/pkcal.h) for C++17.
//
// pkcal::Machine and pkcal::Map own their handles (moved, never copied) and free them in
// their destructors; loading failures throw pkcal::Error with the status, the line and
// column and the message. The kinematics and compensation calls do not throw and do not
// allocate: they return the pkcal_status, as the C functions do, and write into the
// caller's arrays.
#ifndef PKCAL_HPP
#define PKCAL_HPP

#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include "pkcal.h"

namespace pkcal {

/// A machine file or map that cannot be loaded.
class Error : public std::runtime_error {
public:
    explicit Error(const pkcal_error &e)
        : std::runtime_error(e.message), status_(e.code), line_(e.line), column_(e.column) {}
    pkcal_status status() const noexcept { return status_; }
    std::size_t line() const noexcept { return line_; }
    std::size_t column() const noexcept { return column_; }

private:
    pkcal_status status_;
    std::size_t line_, column_;
};

/// The description of a status code.
inline std::string_view describe(pkcal_status s) noexcept { return pkcal_status_str(static_cast<int>(s)); }

class Machine {
public:
    /// Loads a machine from the text of its machine file; throws Error.
    explicit Machine(std::string_view toml) {
        pkcal_error err;
        handle_.reset(pkcal_machine_from_toml(toml.data(), toml.size(), &err));
        if (!handle_) throw Error(err);
    }
    const pkcal_machine *get() const noexcept { return handle_.get(); }
    std::string_view kind() const noexcept { return pkcal_machine_kind(get()); }
    std::size_t commands() const noexcept { return dims().first; }
    std::size_t poses() const noexcept { return dims().second; }
    std::string_view command_axis(std::size_t i) const noexcept { return name(pkcal_machine_command_axis(get(), i)); }
    std::string_view pose_axis(std::size_t i) const noexcept { return name(pkcal_machine_pose_axis(get(), i)); }

    pkcal_status ideal_inverse(const double *pose, double *command) const noexcept {
        return pkcal_ideal_inverse(get(), pose, poses(), command, commands());
    }
    pkcal_status forward(const double *command, double *pose) const noexcept {
        return pkcal_forward(get(), command, commands(), pose, poses());
    }
    pkcal_status inverse(const double *pose, double *command) const noexcept {
        return pkcal_inverse(get(), pose, poses(), command, commands());
    }

private:
    struct Free {
        void operator()(pkcal_machine *m) const noexcept { pkcal_machine_free(m); }
    };
    std::unique_ptr<pkcal_machine, Free> handle_;

    std::pair<std::size_t, std::size_t> dims() const noexcept {
        std::size_t n = 0, m = 0;
        pkcal_machine_dims(get(), &n, &m);
        return {n, m};
    }
    static std::string_view name(const char *p) noexcept { return p != nullptr ? p : ""; }
};

class Map {
public:
    /// Loads a map (JSON from `pkcal calibrate`) for `machine`; throws Error. The machine
    /// must outlive the map.
    Map(std::string_view json, const Machine &machine) : machine_(&machine) {
        pkcal_error err;
        handle_.reset(pkcal_map_from_json(json.data(), json.size(), machine.get(), &err));
        if (!handle_) throw Error(err);
    }
    /// The command that puts the machine on `target` (see pkcal_compensate).
    pkcal_status compensate(const double *target, double *command, pkcal_outside policy = PKCAL_OUTSIDE_REFUSE) const
        noexcept {
        return pkcal_compensate(handle_.get(), machine_->get(), target, machine_->poses(), command,
                                machine_->commands(), static_cast<int>(policy));
    }

private:
    struct Free {
        void operator()(pkcal_map *m) const noexcept { pkcal_map_free(m); }
    };
    std::unique_ptr<pkcal_map, Free> handle_;
    const Machine *machine_;
};

}  // namespace pkcal

#endif  // PKCAL_HPP
