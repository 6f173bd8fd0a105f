#pragma once

#include <stdexcept>
#include <string>

namespace pipewall {

/// Root of every exception pipewall throws on purpose. Messages follow
/// `<where>: <what>, got <value>` so that the failing file, key or stage is named.
class Error : public std::runtime_error {
   public:
    using std::runtime_error::runtime_error;
};

/// Invalid configuration: a JSON key, a `--set` value or a params struct out of range.
class ConfigError : public Error {
   public:
    using Error::Error;
};

/// Input that is readable but unusable: empty cloud, NaN coordinates, not a pipe, wrong units.
class InputError : public Error {
   public:
    using Error::Error;
};

/// A file that cannot be opened, parsed or written, or a codec failure.
class IoError : public Error {
   public:
    using Error::Error;
};

}  // namespace pipewall
