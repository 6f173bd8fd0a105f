#include "io/detail/text_parse.h"

#include <algorithm>
#include <charconv>

namespace pipewall::detail {

bool LineCursor::Next(std::string_view& line) {
    if (rest_.empty()) return false;
    const std::size_t end = rest_.find('\n');
    if (end == std::string_view::npos) {
        line = rest_;
        rest_ = {};
    } else {
        line = rest_.substr(0, end);
        rest_.remove_prefix(end + 1);
    }
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    ++next_line_number_;
    return true;
}

bool LineCursor::NextNonBlank(std::string_view& line) {
    while (Next(line)) {
        if (!IsBlank(line)) return true;
    }
    return false;
}

bool TokenCursor::Next(std::string_view& token) {
    const std::size_t begin = rest_.find_first_not_of(separators_);
    if (begin == std::string_view::npos) {
        rest_ = {};
        return false;
    }
    rest_.remove_prefix(begin);
    const std::size_t end = std::min(rest_.find_first_of(separators_), rest_.size());
    token = rest_.substr(0, end);
    rest_.remove_prefix(end);
    return true;
}

bool TokenCursor::AtEnd() {
    const std::size_t begin = rest_.find_first_not_of(separators_);
    if (begin == std::string_view::npos) rest_ = {};
    return begin == std::string_view::npos;
}

bool ParseDouble(std::string_view token, double& value) {
    // from_chars rejects a leading '+', which some writers emit.
    if (token.size() > 1 && token.front() == '+' && token[1] != '-') token.remove_prefix(1);
    if (token.empty()) return false;
    const char* end = token.data() + token.size();
    const auto [ptr, error] = std::from_chars(token.data(), end, value);
    return error == std::errc() && ptr == end;
}

bool ParseInteger(std::string_view token, long long& value) {
    if (token.size() > 1 && token.front() == '+' && token[1] != '-') token.remove_prefix(1);
    if (token.empty()) return false;
    const char* end = token.data() + token.size();
    const auto [ptr, error] = std::from_chars(token.data(), end, value);
    return error == std::errc() && ptr == end;
}

bool IsBlank(std::string_view text) {
    return text.find_first_not_of(" \t\r\n\f\v") == std::string_view::npos;
}

std::string Quoted(std::string_view token) {
    constexpr std::size_t kMaxShown = 40;
    if (token.size() > kMaxShown) return "'" + std::string(token.substr(0, kMaxShown)) + "...'";
    return "'" + std::string(token) + "'";
}

}  // namespace pipewall::detail
