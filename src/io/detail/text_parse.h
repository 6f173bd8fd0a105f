#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace pipewall::detail {

/// Walks a text buffer line by line (lines counted from `first_line_number`), without copying.
/// A trailing '\r' is stripped so that files written on Windows parse the same.
class LineCursor {
   public:
    explicit LineCursor(std::string_view text, std::size_t first_line_number = 1)
        : rest_(text), next_line_number_(first_line_number) {}

    /// Sets `line` to the next line; false when the text is used up.
    bool Next(std::string_view& line);
    /// Like Next(), skipping lines that hold only whitespace.
    bool NextNonBlank(std::string_view& line);
    /// Number of the line that Next() returned last.
    std::size_t line_number() const { return next_line_number_ - 1; }
    /// Bytes not yet returned (the start of the binary body after a text header).
    std::size_t consumed(std::string_view text) const { return text.size() - rest_.size(); }

   private:
    std::string_view rest_;
    std::size_t next_line_number_;
};

/// Splits a line into tokens separated by runs of any of `separators`.
class TokenCursor {
   public:
    explicit TokenCursor(std::string_view line, std::string_view separators = " \t")
        : rest_(line), separators_(separators) {}

    /// Sets `token` to the next token; false when none is left.
    bool Next(std::string_view& token);
    /// True when only separators are left.
    bool AtEnd();

   private:
    std::string_view rest_;
    std::string_view separators_;
};

/// Parses the whole token as a number (decimal or exponent form, optional sign; "nan" and "inf"
/// are accepted so that callers can report them as non-finite rather than malformed).
bool ParseDouble(std::string_view token, double& value);
/// Parses the whole token as a decimal integer with optional sign.
bool ParseInteger(std::string_view token, long long& value);
/// True when `text` holds only whitespace.
bool IsBlank(std::string_view text);
/// The token in quotes for an error message, shortened when long.
std::string Quoted(std::string_view token);

}  // namespace pipewall::detail
