#include "setting_flags.h"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace pipewall::cli {
namespace {

std::string FlagName(const std::string& key) {
    std::string name = "--" + key;
    std::replace(name.begin(), name.end(), '_', '-');
    return name;
}

bool IsText(const SettingInfo& setting) {
    return setting.kind == SettingInfo::Kind::kTextList || setting.default_json.front() == '"';
}

// The default as a user would type it: 0.05, mm, 0,0,1; nothing for an unset one (null) or an
// empty list.
std::string DefaultText(const SettingInfo& setting) {
    std::string text = setting.default_json;
    if (text == "null") return "";
    if (setting.kind != SettingInfo::Kind::kValue && text.size() >= 2)
        text = text.substr(1, text.size() - 2);
    if (text.size() >= 2 && text.front() == '"') text = text.substr(1, text.size() - 2);
    return text;
}

// A word given for a text setting stays text even when it reads as JSON (a key file named 1,
// an address "null"), as JSON text for the loader.
std::string Quoted(const std::string& word) {
    return nlohmann::json(word).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace

SettingFlags::SettingFlags(CLI::App& command, const std::vector<SettingInfo>& settings) {
    for (const SettingInfo& setting : settings) {
        Flag& flag = flags_.emplace_back();
        flag.setting = setting;
        const std::string name = FlagName(setting.key);
        const std::string type = IsText(setting) ? "TEXT" : "NUMBER";
        switch (setting.kind) {
            case SettingInfo::Kind::kSwitch:
                flag.option = command.add_flag(name, flag.on, setting.help);
                break;
            case SettingInfo::Kind::kList:
                flag.option = command.add_option(name, flag.values, setting.help)->delimiter(',');
                // Without an arity, as many values as given (`--voxels 3,2,1`).
                if (setting.arity > 0) flag.option->expected(setting.arity);
                break;
            case SettingInfo::Kind::kTextList:
                flag.option = command.add_option(name, flag.values, setting.help);
                break;
            case SettingInfo::Kind::kValue:
                flag.option = command.add_option(name, flag.values, setting.help)->expected(1);
                break;
        }
        if (setting.kind != SettingInfo::Kind::kSwitch) {
            flag.option->type_name(type)->default_str(DefaultText(setting));
        }
    }
}

std::vector<std::string> SettingFlags::Assignments() const {
    std::vector<std::string> assignments;
    for (const Flag& flag : flags_) {
        if (flag.option->count() == 0) continue;
        const SettingInfo& setting = flag.setting;
        switch (setting.kind) {
            case SettingInfo::Kind::kSwitch:
                assignments.push_back(setting.key + "=" + (flag.on ? "true" : "false"));
                break;
            case SettingInfo::Kind::kList:
            case SettingInfo::Kind::kTextList: {
                std::string list;
                for (const std::string& value : flag.values) {
                    list += (list.empty() ? "" : ",") + (IsText(setting) ? Quoted(value) : value);
                }
                assignments.push_back(setting.key + "=[" + list + "]");
                break;
            }
            case SettingInfo::Kind::kValue: {
                // Given twice, the later wins, as with --set.
                const std::string& value = flag.values.back();
                assignments.push_back(setting.key + "=" +
                                      (IsText(setting) ? Quoted(value) : value));
                break;
            }
        }
    }
    return assignments;
}

CLI::Option* SettingFlags::Option(const std::string& key) const {
    for (const Flag& flag : flags_) {
        if (flag.setting.key == key) return flag.option;
    }
    throw std::logic_error("no command-line flag for setting " + key);
}

CommandSettings::CommandSettings(CLI::App& command, const std::vector<SettingInfo>& settings,
                                 const std::string& file_help) {
    command.add_option("--config", file_, file_help + "; flags and --set apply on top")
        ->check(CLI::ExistingFile);
    command.add_option("--set", overrides_,
                       "Set a key: key=value (repeatable; applied after the flags)");
    flags_ = std::make_unique<SettingFlags>(command, settings);
}

std::vector<std::string> CommandSettings::Assignments() const {
    std::vector<std::string> assignments = flags_->Assignments();
    assignments.insert(assignments.end(), overrides_.begin(), overrides_.end());
    return assignments;
}

}  // namespace pipewall::cli
