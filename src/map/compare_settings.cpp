#include "pipewall/map/compare_settings.h"

#include <string>
#include <utility>

#include "core/format.h"
#include "json/settings.h"
#include "pipewall/error.h"

namespace pipewall {
namespace detail {

// Outside an unnamed namespace: the settings visitors find Visit through their own namespace.
template <typename V>
void Visit(V& v, CompareParams& p) {
    v.Optional("max_rmse", p.max_rmse, "QA: exit 3 when the RMSE of B - A exceeds this, mm");
    v.Optional("max_abs", p.max_abs, "QA: exit 3 when the largest |B - A| exceeds this, mm");
    v.Optional("max_missing", p.max_missing,
               "QA: exit 3 when more pixels than this are measured in A (outside its holes) but "
               "missing in B");
}

}  // namespace detail

void CompareParams::Validate() const {
    for (const auto& [key, limit] :
         {std::pair{"max_rmse", max_rmse}, std::pair{"max_abs", max_abs}}) {
        if (limit < 0.0) {  // NaN, unset, compares false
            throw ConfigError(std::string("compare: ") + key + " must be >= 0, got " +
                              detail::FormatNumber(limit));
        }
    }
}

std::vector<SettingInfo> CompareSettings() { return detail::DescribeSettings(CompareParams{}); }

CompareParams LoadCompareParams(const std::string& path,
                                const std::vector<std::string>& assignments) {
    const CompareParams params = detail::ReadSettings<CompareParams>("compare", path, assignments);
    detail::ValidateSettings(path, [&] { params.Validate(); });
    return params;
}

std::string CompareParamsJson(const CompareParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

}  // namespace pipewall
