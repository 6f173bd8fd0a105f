#include "pipewall/batch/batch.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "core/timing.h"
#include "pipewall/batch/batch_settings.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/io/file_hash.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/map/compare.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/provenance.h"
#include "pipewall/version.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Measured peaks of `pipewall run` with the default pipeline (benchmarks/results/batch.md):
// 0.20 GiB for 0.3 M points, 0.31 for 2 M, 0.58 for 6 M.
constexpr double kBaseGib = 0.18;
constexpr double kGibPerMillionPoints = 0.066;
// The estimate is a planning figure; this margin covers the spread of scans of one size.
constexpr double kEstimateMargin = 1.25;
constexpr auto kPoll = std::chrono::milliseconds(200);

volatile std::sig_atomic_t g_stop_signal = 0;
void OnStopSignal(int signal) { g_stop_signal = signal; }

// Installs the handlers for the batch's lifetime and restores the old ones after.
class StopSignals {
   public:
    StopSignals() {
        g_stop_signal = 0;
        struct sigaction action {};
        action.sa_handler = OnStopSignal;
        sigemptyset(&action.sa_mask);
        sigaction(SIGINT, &action, &old_int_);
        sigaction(SIGTERM, &action, &old_term_);
    }
    ~StopSignals() {
        sigaction(SIGINT, &old_int_, nullptr);
        sigaction(SIGTERM, &old_term_, nullptr);
    }
    bool stopped() const { return g_stop_signal != 0; }

   private:
    struct sigaction old_int_ {}, old_term_ {};
};

std::string ShardTag(const std::optional<BatchShard>& shard) {
    return shard ? "shard-" + std::to_string(shard->index) + "-of-" + std::to_string(shard->count)
                 : "all";
}

double AvailableMemoryGib() {
    std::ifstream meminfo("/proc/meminfo");
    std::string key;
    double kib = 0.0;
    while (meminfo >> key >> kib) {
        if (key == "MemAvailable:") return kib / (1024.0 * 1024.0);
        meminfo.ignore(256, '\n');
    }
    return 4.0;
}

// Flushes a file or folder to disk, so a rename after it publishes complete data.
void Sync(const fs::path& path, bool directory) {
    const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
    if (fd < 0) throw IoError(path.string() + ": cannot open to sync: " + std::strerror(errno));
    const int result = ::fsync(fd);
    ::close(fd);
    if (result != 0) throw IoError(path.string() + ": fsync failed: " + std::strerror(errno));
}

void SyncTree(const fs::path& folder) {
    for (const auto& entry : fs::recursive_directory_iterator(folder)) {
        Sync(entry.path(), entry.is_directory());
    }
    Sync(folder, true);
}

std::string Trimmed(std::string line) {
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    return line;
}

// The run's own error line, or how its process ended.
std::string FailureReason(const fs::path& log, int status) {
    std::ifstream in(log);
    std::string line, error;
    while (std::getline(in, line)) {
        if (line.rfind("error: ", 0) == 0) error = Trimmed(line.substr(7));
    }
    if (!error.empty()) return error;
    if (WIFSIGNALED(status)) {
        return std::string("pipewall run was killed by signal ") +
               std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
    }
    return "pipewall run exited with status " + std::to_string(WEXITSTATUS(status));
}

// The map's most common thickness (0.01 mm bins): its nominal wall, which pits do not move.
double NominalThickness(const ThicknessMap& map) {
    std::map<long, std::size_t> bins;
    for (float t : map.thickness) {
        if (std::isfinite(t)) ++bins[std::lround(t / 0.01)];
    }
    long best = 0;
    std::size_t best_count = 0;
    for (const auto& [bin, count] : bins) {
        if (count > best_count) {
            best_count = count;
            best = bin;
        }
    }
    return best * 0.01;
}

json RowJson(const BatchScanResult& r, std::size_t position) {
    const auto number = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
    return {{"id", r.id},
            {"position", position},
            {"status", r.status},
            {"error", r.error},
            {"coverage", number(r.coverage)},
            {"min_thickness", number(r.min_thickness)},
            {"nominal_thickness", number(r.nominal_thickness)},
            {"deepest_pit", number(r.deepest_pit)},
            {"rmse", r.rmse ? number(*r.rmse) : json(nullptr)},
            {"seconds", r.seconds},
            {"peak_gib", r.peak_gib},
            {"estimated_gib", r.estimated_gib},
            {"input_hash", r.input_hash},
            {"config_hash", r.config_hash},
            {"outputs", r.outputs}};
}

BatchScanResult RowFromJson(const json& j) {
    const auto number = [&](const char* key) {
        return j.contains(key) && j[key].is_number() ? j[key].get<double>()
                                                     : std::numeric_limits<double>::quiet_NaN();
    };
    BatchScanResult r;
    r.id = j.value("id", "");
    r.status = j.value("status", "");
    r.error = j.value("error", "");
    r.coverage = number("coverage");
    r.min_thickness = number("min_thickness");
    r.nominal_thickness = number("nominal_thickness");
    r.deepest_pit = number("deepest_pit");
    if (j.contains("rmse") && j["rmse"].is_number()) r.rmse = j["rmse"].get<double>();
    r.seconds = number("seconds");
    r.peak_gib = number("peak_gib");
    r.estimated_gib = number("estimated_gib");
    r.input_hash = j.value("input_hash", "");
    r.config_hash = j.value("config_hash", "");
    r.outputs = j.value("outputs", "");
    return r;
}

std::string CsvField(const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string quoted = "\"";
    for (char c : s) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
    return quoted + "\"";
}

std::string Fixed(double v, int digits) {
    if (!std::isfinite(v)) return "";
    std::ostringstream out;
    out.setf(std::ios::fixed);
    out.precision(digits);
    out << v;
    return out.str();
}

std::string HtmlEscape(const std::string& s) {
    std::string out;
    for (char c : s) {
        out += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : c == '"' ? "&quot;"
                                                                              : std::string(1, c);
    }
    return out;
}

struct Summaries {
    std::string json, csv, html;
};

Summaries RenderSummaries(const std::string& manifest, const std::vector<BatchScanResult>& rows,
                          const std::vector<std::size_t>& positions, const json& provenance) {
    Summaries out;
    json list = json::array();
    for (std::size_t i = 0; i < rows.size(); ++i) list.push_back(RowJson(rows[i], positions[i]));
    std::size_t failed = 0;
    for (const BatchScanResult& r : rows) failed += r.status == "failed";
    out.json = json{{"pipewall_version", kVersion},
                    {"manifest", manifest},
                    {"scans", list},
                    {"succeeded", rows.size() - failed},
                    {"failed", failed},
                    {"provenance", provenance}}
                   .dump(2) +
               "\n";
    std::ostringstream csv;
    csv << "id,status,coverage,min_thickness_mm,nominal_thickness_mm,deepest_pit_mm,rmse_mm,"
           "seconds,peak_gib,estimated_gib,outputs,error\n";
    for (const BatchScanResult& r : rows) {
        csv << CsvField(r.id) << ',' << r.status << ',' << Fixed(r.coverage, 5) << ','
            << Fixed(r.min_thickness, 4) << ',' << Fixed(r.nominal_thickness, 4) << ','
            << Fixed(r.deepest_pit, 4) << ',' << (r.rmse ? Fixed(*r.rmse, 5) : "") << ','
            << Fixed(r.seconds, 2) << ',' << Fixed(r.peak_gib, 3) << ','
            << Fixed(r.estimated_gib, 3) << ',' << CsvField(r.outputs) << ','
            << CsvField(r.error) << '\n';
    }
    out.csv = csv.str();
    std::ostringstream html;
    html << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>pipewall batch</title>"
            "<style>body{font-family:sans-serif}table{border-collapse:collapse}td,th{border:1px "
            "solid #ccc;padding:3px 8px;text-align:right}td.l{text-align:left}"
            "tr.failed{background:#fdd}</style></head><body>\n<h1>pipewall batch</h1>\n<p>"
         << HtmlEscape(manifest) << ": " << rows.size() - failed << " succeeded, " << failed
         << " failed</p>\n<table>\n<tr><th>scan</th><th>status</th><th>coverage %</th><th>min "
            "thickness mm</th><th>nominal mm</th><th>deepest pit mm</th><th>RMSE mm</th>"
            "<th>time s</th><th>peak GiB</th><th>outputs</th><th>error</th></tr>\n";
    for (const BatchScanResult& r : rows) {
        const bool ok = r.status != "failed";
        html << "<tr class=\"" << r.status << "\"><td class=\"l\">" << HtmlEscape(r.id)
             << "</td><td class=\"l\">" << r.status << "</td><td>"
             << (ok ? Fixed(100.0 * r.coverage, 2) : "") << "</td><td>"
             << (ok ? Fixed(r.min_thickness, 3) : "") << "</td><td>"
             << (ok ? Fixed(r.nominal_thickness, 2) : "") << "</td><td>"
             << (ok ? Fixed(r.deepest_pit, 3) : "") << "</td><td>"
             << (r.rmse ? Fixed(*r.rmse, 4) : "") << "</td><td>" << Fixed(r.seconds, 1)
             << "</td><td>" << Fixed(r.peak_gib, 2) << "</td><td class=\"l\">";
        if (ok) {
            html << "<a href=\"" << HtmlEscape(r.outputs) << "/thickness.png\">map</a> <a href=\""
                 << HtmlEscape(r.outputs) << "/summary.json\">summary</a>";
        }
        html << "</td><td class=\"l\">" << HtmlEscape(r.error) << "</td></tr>\n";
    }
    html << "</table>\n</body></html>\n";
    out.html = html.str();
    return out;
}

json BatchProvenance(std::chrono::system_clock::time_point started) {
    return {{"host", HostName()},
            {"started", UtcTimestamp(started)},
            {"finished", UtcTimestamp(std::chrono::system_clock::now())}};
}

// One scan ready to run, or settled before running.
struct Planned {
    std::size_t position = 0;  // in the manifest
    BatchScanResult result;
    bool settled = false;  // skipped, or failed before running
};

struct Running {
    std::size_t plan = 0;
    pid_t pid = -1;
    fs::path staging;
    Clock::time_point start;
};

pid_t Launch(const BatchOptions& options, const BatchScan& scan, const fs::path& staging) {
    std::vector<std::string> args = {options.executable, "run"};
    args.insert(args.end(), scan.inputs.begin(), scan.inputs.end());
    args.insert(args.end(), {"-o", (staging / "out").string(), "--progress-file",
                             (staging / "progress").string()});
    if (!options.config_path.empty()) args.insert(args.end(), {"--config", options.config_path});
    for (const auto* list : {&options.overrides, &scan.overrides}) {
        for (const std::string& o : *list) args.insert(args.end(), {"--set", o});
    }
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string log = (staging / "run.log").string();
    const pid_t parent = ::getpid();
    const pid_t pid = ::fork();
    if (pid < 0) throw IoError(std::string("batch: cannot start a process: ") + std::strerror(errno));
    if (pid == 0) {
        // The scan dies with the batch (kill -9 included): no orphan keeps writing.
        ::prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (::getppid() != parent) ::_exit(127);
        const int out = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int in = ::open("/dev/null", O_RDONLY);
        if (out < 0 || in < 0) ::_exit(127);
        ::dup2(in, 0);
        ::dup2(out, 1);
        ::dup2(out, 2);
        ::execv(argv[0], argv.data());
        ::_exit(127);
    }
    return pid;
}

std::string ReadProgress(const fs::path& staging) {
    std::ifstream in(staging / "progress");
    std::string line;
    std::getline(in, line);
    return line;
}

void ValidateBatchOptions(const BatchOptions& options) {
    if (options.output_dir.empty()) throw ConfigError("batch: an output directory is required");
    // The settings' own check, so the library's callers get the command line's messages.
    BatchParams settings;
    settings.jobs = options.jobs;
    settings.memory_gib = options.memory_gib;
    settings.Validate();
    if (::access(options.executable.c_str(), X_OK) != 0) {
        throw ConfigError("batch: cannot run " + options.executable);
    }
}

struct BatchFolders {
    fs::path out;
    fs::path scans;         // committed scans, one folder each
    fs::path staging_root;  // this task's scans while they run
};

BatchFolders PrepareBatchFolders(const BatchOptions& options) {
    BatchFolders folders;
    folders.out = options.output_dir;
    folders.scans = folders.out / "scans";
    // Each shard stages apart: a requeued task clears what it left, not a running neighbour's.
    folders.staging_root = folders.out / ".staging" / ShardTag(options.shard);
    std::error_code ec;
    fs::remove_all(folders.staging_root, ec);
    CreateOutputDirectory(folders.scans.string());
    CreateOutputDirectory(folders.staging_root.string());
    return folders;
}

// This task's staging, then the staging folder itself when no other shard stages there.
void RemoveStaging(const fs::path& staging_root) {
    std::error_code ec;
    fs::remove_all(staging_root, ec);
    fs::remove(staging_root.parent_path(), ec);
}

// The row an earlier run committed for this scan, when it had the same inputs, config and
// version; nullopt when there is none or it does not match.
std::optional<BatchScanResult> EarlierCommit(const fs::path& scan_dir,
                                             const BatchScanResult& planned) {
    std::ifstream commit(scan_dir / "commit.json");
    if (!commit) return std::nullopt;
    const json j = json::parse(commit, nullptr, /*allow_exceptions=*/false);
    if (!j.is_discarded() && j.value("version", "") == kVersion &&
        j.value("input_hash", "") == planned.input_hash &&
        j.value("config_hash", "") == planned.config_hash && j.contains("row")) {
        return RowFromJson(j["row"]);
    }
    return std::nullopt;
}

Planned PlanScan(const BatchScan& scan, std::size_t position, const BatchOptions& options,
                 double budget, const fs::path& scans_dir) {
    Planned planned;
    planned.position = position;
    BatchScanResult& r = planned.result;
    r.id = scan.id;
    try {
        std::vector<std::string> overrides = options.overrides;
        overrides.insert(overrides.end(), scan.overrides.begin(), scan.overrides.end());
        r.config_hash = PipelineConfigHash(LoadPipelineConfig(options.config_path, overrides));
        for (const std::string& input : scan.inputs) {
            r.input_hash += (r.input_hash.empty() ? "" : "+") + FileContentHash(input);
        }
        r.estimated_gib = EstimateRunMemoryGib(scan.inputs);
    } catch (const Error& e) {
        r.status = "failed";
        r.error = e.what();
        planned.settled = true;
        return planned;
    }
    // Committed by an earlier run with the same inputs, config and version: kept as is.
    if (std::optional<BatchScanResult> committed = EarlierCommit(scans_dir / scan.id, r)) {
        r = std::move(*committed);
        r.status = "skipped";
        planned.settled = true;
    }
    if (!planned.settled && r.estimated_gib > budget) {
        r.status = "failed";
        r.error = "needs about " + Fixed(r.estimated_gib, 2) +
                  " GiB (estimated from its point count), more than the batch's memory budget " +
                  Fixed(budget, 2) + " GiB (--memory-gib)";
        planned.settled = true;
    }
    return planned;
}

// The scans of this task (its shard of the manifest), in manifest order.
std::vector<Planned> PlanScans(const BatchManifest& manifest, const BatchOptions& options,
                               double budget, const fs::path& scans_dir) {
    std::vector<Planned> plan;
    for (std::size_t p = 0; p < manifest.scans.size(); ++p) {
        if (options.shard && int(p % std::size_t(options.shard->count)) != options.shard->index) {
            continue;
        }
        plan.push_back(PlanScan(manifest.scans[p], p, options, budget, scans_dir));
    }
    return plan;
}

// A finished run's figures from its staged summary and map. Throws when they cannot be read,
// with the row filled as far as it got.
void ReadRunFigures(const fs::path& staged, const std::string& truth, BatchScanResult& r) {
    const json summary = json::parse(std::ifstream(staged / "summary.json"));
    const ThicknessMap map = ReadThicknessExr((staged / "thickness.exr").string());
    r.coverage = summary["map_before_filling"]["coverage"].get<double>();
    r.min_thickness = summary["map_after_filling"]["min"].get<double>();
    r.nominal_thickness = NominalThickness(map);
    r.deepest_pit = r.nominal_thickness - r.min_thickness;
    if (!truth.empty()) {
        try {
            r.rmse = CompareMaps(ReadThicknessExr(truth), map).stats.rmse;
        } catch (const Error& e) {
            r.error = std::string("not compared with its truth: ") + e.what();
        }
    }
}

// The whole folder goes in at once: synced, then renamed over any earlier one (moved aside
// first, so a kill between the two renames leaves no mix, only a redo).
void PublishScanFolder(const fs::path& staged, const fs::path& scans_dir, const std::string& id,
                       const fs::path& aside) {
    SyncTree(staged);
    const fs::path final_dir = scans_dir / id;
    if (fs::exists(final_dir)) fs::rename(final_dir, aside);
    fs::rename(staged, final_dir);
    Sync(scans_dir, true);
}

// Runs the planned scans, as many at a time as `jobs` and the memory budget allow, and settles
// each as its process ends.
class BatchScheduler {
   public:
    BatchScheduler(const BatchManifest& manifest, const BatchOptions& options, double budget,
                   BatchFolders folders, std::vector<Planned> plan)
        : manifest_(manifest),
          options_(options),
          budget_(budget),
          folders_(std::move(folders)),
          plan_(std::move(plan)) {
        for (std::size_t i = 0; i < plan_.size(); ++i) {
            if (!plan_[i].settled) queue_.push_back(i);
        }
        for (const Planned& p : plan_) {
            finished_ += p.settled;
            failed_ += p.settled && p.result.status == "failed";
        }
    }

    // Until every scan has finished, or a stop signal came.
    void Run(const StopSignals& signals) {
        while (!queue_.empty() || !running_.empty()) {
            if (signals.stopped()) break;
            LaunchWhileRoom();
            ReportProgress();
            int status = 0;
            struct rusage usage {};
            const pid_t done = ::wait4(-1, &status, WNOHANG, &usage);
            if (done <= 0) {
                std::this_thread::sleep_for(kPoll);
                continue;
            }
            const auto it = std::find_if(running_.begin(), running_.end(),
                                         [&](const Running& r) { return r.pid == done; });
            if (it == running_.end()) continue;
            const Running job = *it;
            running_.erase(it);
            Settle(job, status, usage);
        }
    }

    void StopRunningScans() {
        for (const Running& r : running_) ::kill(r.pid, SIGTERM);
        for (const Running& r : running_) ::waitpid(r.pid, nullptr, 0);
    }

    const std::vector<Planned>& plan() const { return plan_; }

   private:
    double InUse() const {
        double sum = 0.0;
        for (const Running& r : running_) sum += plan_[r.plan].result.estimated_gib;
        return sum;
    }

    void LaunchWhileRoom() {
        while (
            !queue_.empty() && int(running_.size()) < options_.jobs &&
            (running_.empty() || InUse() + plan_[queue_.front()].result.estimated_gib <= budget_)) {
            const std::size_t i = queue_.front();
            queue_.pop_front();
            Running r;
            r.plan = i;
            r.staging = folders_.staging_root / plan_[i].result.id;
            std::error_code ec;
            fs::create_directories(r.staging, ec);
            r.start = Clock::now();
            r.pid = Launch(options_, manifest_.scans[plan_[i].position], r.staging);
            running_.push_back(r);
        }
    }

    void ReportProgress() const {
        if (!options_.progress) return;
        std::string line = "batch " + std::to_string(finished_) + "/" +
                           std::to_string(plan_.size()) +
                           (failed_ ? " (" + std::to_string(failed_) + " failed)" : "");
        if (!running_.empty()) {
            line += " running:";
            for (const Running& r : running_) {
                const std::string stage = ReadProgress(r.staging);
                line += " " + plan_[r.plan].result.id + (stage.empty() ? "" : " " + stage);
            }
        }
        const std::size_t left = queue_.size() + running_.size();
        if (run_count_ > 0 && left > 0) {
            const double eta = run_seconds_ / double(run_count_) * double(left) /
                               double(std::min<std::size_t>(options_.jobs, left));
            line += " ETA " + std::to_string(int(eta)) + " s";
        }
        options_.progress(line);
    }

    void Settle(const Running& job, int status, const struct rusage& usage) {
        BatchScanResult& r = plan_[job.plan].result;
        r.seconds = detail::SecondsSince(job.start);
        r.peak_gib = double(usage.ru_maxrss) / (1024.0 * 1024.0);
        ++finished_;
        ++run_count_;
        run_seconds_ += r.seconds;
        std::error_code ec;
        if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0)) {
            r.status = "failed";
            r.error = FailureReason(job.staging / "run.log", status);
            ++failed_;
            fs::remove_all(job.staging, ec);
            return;
        }
        try {
            CommitOutputs(job, r);
        } catch (const std::exception& e) {
            r.status = "failed";
            r.error = std::string("could not commit its outputs: ") + e.what();
            ++failed_;
            fs::remove_all(job.staging, ec);
        }
    }

    void CommitOutputs(const Running& job, BatchScanResult& r) {
        const fs::path staged = job.staging / "out";
        const std::size_t position = plan_[job.plan].position;
        ReadRunFigures(staged, manifest_.scans[position].truth, r);
        r.status = "done";
        r.outputs = "scans/" + r.id;
        const json commit = {{"version", kVersion},
                             {"input_hash", r.input_hash},
                             {"config_hash", r.config_hash},
                             {"row", RowJson(r, position)}};
        std::ofstream(staged / "commit.json") << commit.dump(2) << "\n";
        PublishScanFolder(staged, folders_.scans, r.id, job.staging / "replaced");
        std::error_code ec;
        fs::remove_all(job.staging, ec);
    }

    const BatchManifest& manifest_;
    const BatchOptions& options_;
    const double budget_;
    const BatchFolders folders_;
    std::vector<Planned> plan_;
    std::deque<std::size_t> queue_;  // into plan_, in launch order
    std::vector<Running> running_;
    std::size_t finished_ = 0, failed_ = 0, run_count_ = 0;
    double run_seconds_ = 0.0;  // of the run_count_ scans run so far, for the ETA
};

// The rows (at their manifest positions) and their counts, with the summaries written: one JSON
// for a shard, for CollectBatch to merge; JSON, CSV and HTML for a whole batch.
BatchReport WriteBatchSummaries(const std::string& manifest_path,
                                const std::optional<BatchShard>& shard, const fs::path& out,
                                std::vector<BatchScanResult> rows,
                                const std::vector<std::size_t>& positions,
                                std::chrono::system_clock::time_point wall_start) {
    BatchReport report;
    for (const BatchScanResult& row : rows) (row.status == "failed" ? report.failed : report.succeeded) += 1;
    const Summaries summaries =
        RenderSummaries(manifest_path, rows, positions, BatchProvenance(wall_start));
    OutputTransaction outputs;
    if (shard) {
        report.summary_json = (out / ("batch_summary." + ShardTag(shard) + ".json")).string();
        outputs.StageText(report.summary_json, summaries.json);
    } else {
        report.summary_json = (out / "batch_summary.json").string();
        report.summary_csv = (out / "batch_summary.csv").string();
        report.summary_html = (out / "index.html").string();
        outputs.StageText(report.summary_json, summaries.json);
        outputs.StageText(report.summary_csv, summaries.csv);
        outputs.StageText(report.summary_html, summaries.html);
    }
    outputs.Commit();
    report.scans = std::move(rows);
    return report;
}

}  // namespace

double EstimateRunMemoryGib(const std::vector<std::string>& inputs) {
    double points = 0.0;
    for (const std::string& input : inputs) points += double(ProbePointCount(input));
    return kEstimateMargin * (kBaseGib + kGibPerMillionPoints * points / 1e6);
}

BatchReport RunBatch(const BatchManifest& manifest, const BatchOptions& options) {
    ValidateBatchOptions(options);
    // A shared config that does not load fails the whole batch at once, not every scan.
    LoadPipelineConfig(options.config_path, options.overrides);
    const double budget =
        options.memory_gib > 0.0 ? options.memory_gib : 0.8 * AvailableMemoryGib();
    const auto wall_start = std::chrono::system_clock::now();
    const BatchFolders folders = PrepareBatchFolders(options);
    std::vector<Planned> plan = PlanScans(manifest, options, budget, folders.scans);

    StopSignals signals;
    BatchScheduler scheduler(manifest, options, budget, folders, std::move(plan));
    scheduler.Run(signals);
    if (signals.stopped()) {
        // Stopped: the running scans go, with their staging; nothing half-written stays.
        scheduler.StopRunningScans();
        RemoveStaging(folders.staging_root);
        BatchReport report;
        report.interrupted = true;
        for (const Planned& p : scheduler.plan()) report.scans.push_back(p.result);
        return report;
    }
    RemoveStaging(folders.staging_root);
    std::vector<BatchScanResult> rows;
    std::vector<std::size_t> positions;
    for (const Planned& p : scheduler.plan()) {
        rows.push_back(p.result);
        positions.push_back(p.position);
    }
    return WriteBatchSummaries(manifest.path, options.shard, folders.out, std::move(rows), positions,
                               wall_start);
}

BatchReport CollectBatch(const std::string& output_dir) {
    std::map<int, std::vector<fs::path>> by_count;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(output_dir, ec)) {
        const std::string name = entry.path().filename().string();
        int index = 0, count = 0;
        char tail[8] = {};
        if (std::sscanf(name.c_str(), "batch_summary.shard-%d-of-%d.%4s", &index, &count, tail) == 3 &&
            std::string(tail) == "json") {
            by_count[count].push_back(entry.path());
        }
    }
    if (ec) throw IoError(output_dir + ": cannot list the batch folder: " + ec.message());
    if (by_count.size() != 1) {
        throw InputError(output_dir + ": expected the shard summaries of one job array " +
                         "(batch_summary.shard-<i>-of-<n>.json), found " +
                         std::to_string(by_count.size()) + " sets");
    }
    const int count = by_count.begin()->first;
    std::vector<std::pair<std::size_t, BatchScanResult>> rows;
    std::string manifest;
    for (int index = 0; index < count; ++index) {
        const fs::path path = fs::path(output_dir) / ("batch_summary.shard-" + std::to_string(index) +
                                                      "-of-" + std::to_string(count) + ".json");
        std::ifstream in(path);
        if (!in) throw InputError(path.string() + ": this shard's summary is missing; rerun its task");
        const json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
        if (j.is_discarded()) throw InputError(path.string() + ": not valid JSON");
        const std::string m = j.value("manifest", "");
        if (index > 0 && m != manifest) {
            throw InputError(path.string() + ": summarises manifest " + m + ", shard 0 " + manifest);
        }
        manifest = m;
        for (const json& row : j["scans"]) rows.emplace_back(row.value("position", std::size_t(0)), RowFromJson(row));
    }
    std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<BatchScanResult> merged;
    std::vector<std::size_t> positions;
    for (auto& [position, row] : rows) {
        positions.push_back(position);
        merged.push_back(std::move(row));
    }
    return WriteBatchSummaries(manifest, std::nullopt, output_dir, std::move(merged), positions,
                               std::chrono::system_clock::now());
}

}  // namespace pipewall
