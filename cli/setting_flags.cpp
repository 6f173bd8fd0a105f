#include "setting_flags.h"

#include <algorithm>

namespace pipewall::cli {
namespace {

std::string FlagName(const std::string& key) {
    std::string name = "--" + key;
    std::replace(name.begin(), name.end(), '_', '-');
    return name;
}

// The default as a user would type it: 0.05, mm, 0,0,1.
std::string DefaultText(const SettingInfo& setting) {
    std::string text = setting.default_json;
    if (setting.kind == SettingInfo::Kind::kList && text.size() >= 2) text = text.substr(1, text.size() - 2);
    if (text.size() >= 2 && text.front() == '"') text = text.substr(1, text.size() - 2);
    return text;
}

// What help shows for the value: a number unless the default is a word.
std::string TypeName(const SettingInfo& setting) {
    return setting.default_json.front() == '"' ? "TEXT" : "NUMBER";
}

}  // namespace

SettingFlags::SettingFlags(CLI::App& command, const std::vector<SettingInfo>& settings) {
    for (const SettingInfo& setting : settings) {
        Flag& flag = flags_.emplace_back();
        flag.setting = setting;
        const std::string name = FlagName(setting.key);
        switch (setting.kind) {
            case SettingInfo::Kind::kSwitch:
                flag.option = command.add_flag(name, flag.on, setting.help);
                break;
            case SettingInfo::Kind::kList:
                flag.option = command.add_option(name, flag.values, setting.help)
                                  ->expected(setting.arity)
                                  ->delimiter(',')
                                  ->type_name(TypeName(setting))
                                  ->default_str(DefaultText(setting));
                break;
            case SettingInfo::Kind::kValue:
                flag.option = command.add_option(name, flag.values, setting.help)
                                  ->expected(1)
                                  ->type_name(TypeName(setting))
                                  ->default_str(DefaultText(setting));
                break;
        }
    }
}

std::vector<std::string> SettingFlags::Assignments() const {
    std::vector<std::string> assignments;
    for (const Flag& flag : flags_) {
        if (flag.option->count() == 0) continue;
        const std::string& key = flag.setting.key;
        switch (flag.setting.kind) {
            case SettingInfo::Kind::kSwitch:
                assignments.push_back(key + "=" + (flag.on ? "true" : "false"));
                break;
            case SettingInfo::Kind::kList: {
                std::string list;
                for (const std::string& value : flag.values) list += (list.empty() ? "" : ",") + value;
                assignments.push_back(key + "=[" + list + "]");
                break;
            }
            case SettingInfo::Kind::kValue:
                assignments.push_back(key + "=" + flag.values.front());
                break;
        }
    }
    return assignments;
}

}  // namespace pipewall::cli
