#include "metrics.h"

#include <algorithm>
#include <cstdio>
#include <map>

#include <unistd.h>

namespace hardline {

namespace {
// The second field of /proc/self/statm, in pages (Prometheus's process collector reads the same).
uint64_t resident_bytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  unsigned long long size = 0, resident = 0;
  const int got = std::fscanf(f, "%llu %llu", &size, &resident);
  std::fclose(f);
  return got == 2 ? resident * uint64_t(sysconf(_SC_PAGESIZE)) : 0;
}
}  // namespace

void Metrics::frame(bool stream, double frame_ms, bool late, uint64_t rays, uint64_t bytes) {
  std::lock_guard lock(mutex_);
  Frames& f = stream ? stream_ : still_;
  ++f.count;
  if (late) ++f.late;
  f.rays += rays;
  f.bytes += bytes;
  f.sum_ms += frame_ms;
  for (size_t i = 0; i < kBucketsMs.size(); ++i)
    if (frame_ms <= kBucketsMs[i]) ++f.buckets[i];  // cumulative, as Prometheus wants
}

void Metrics::http_request(int status) {
  std::lock_guard lock(mutex_);
  for (auto& [s, n] : http_)
    if (s == status) {
      ++n;
      return;
    }
  http_.push_back({status, 1});
}

std::string Metrics::prometheus(const std::vector<SceneListing>& scenes) const {
  std::string out;
  char line[256];
  auto add = [&](const char* fmt, auto... args) {
    std::snprintf(line, sizeof line, fmt, args...);
    out += line;
  };
  std::lock_guard lock(mutex_);
  out += "# HELP hardline_frames_total Frames handed to the socket (stream) or returned (still).\n";
  out += "# TYPE hardline_frames_total counter\n";
  add("hardline_frames_total{kind=\"stream\"} %llu\n", (unsigned long long)stream_.count);
  add("hardline_frames_total{kind=\"still\"} %llu\n", (unsigned long long)still_.count);
  out += "# HELP hardline_deadline_misses_total Frames whose server time exceeded their deadline.\n";
  out += "# TYPE hardline_deadline_misses_total counter\n";
  add("hardline_deadline_misses_total{kind=\"stream\"} %llu\n", (unsigned long long)stream_.late);
  add("hardline_deadline_misses_total{kind=\"still\"} %llu\n", (unsigned long long)still_.late);
  out += "# HELP hardline_frame_seconds Server time per frame, start to socket.\n";
  out += "# TYPE hardline_frame_seconds histogram\n";
  for (const auto& [kind, f] : {std::pair<const char*, const Frames*>{"stream", &stream_}, {"still", &still_}}) {
    for (size_t i = 0; i < kBucketsMs.size(); ++i)
      add("hardline_frame_seconds_bucket{kind=\"%s\",le=\"%g\"} %llu\n", kind, kBucketsMs[i] / 1000.0,
          (unsigned long long)f->buckets[i]);
    add("hardline_frame_seconds_bucket{kind=\"%s\",le=\"+Inf\"} %llu\n", kind, (unsigned long long)f->count);
    add("hardline_frame_seconds_sum{kind=\"%s\"} %.6f\n", kind, f->sum_ms / 1000.0);
    add("hardline_frame_seconds_count{kind=\"%s\"} %llu\n", kind, (unsigned long long)f->count);
  }
  out += "# HELP hardline_frames_skipped_total Frame slots lost to a frame still in flight.\n";
  out += "# TYPE hardline_frames_skipped_total counter\n";
  add("hardline_frames_skipped_total %llu\n", (unsigned long long)frames_skipped_.load());
  out += "# HELP hardline_rays_total Rays traced.\n# TYPE hardline_rays_total counter\n";
  add("hardline_rays_total %llu\n", (unsigned long long)(stream_.rays + still_.rays));
  out += "# HELP hardline_sent_bytes_total Encoded image bytes sent.\n# TYPE hardline_sent_bytes_total counter\n";
  add("hardline_sent_bytes_total %llu\n", (unsigned long long)(stream_.bytes + still_.bytes));
  out += "# HELP hardline_sessions Streaming sessions open now.\n# TYPE hardline_sessions gauge\n";
  add("hardline_sessions %lld\n", (long long)sessions_active_.load());
  out += "# HELP hardline_sessions_total Streaming sessions admitted.\n# TYPE hardline_sessions_total counter\n";
  add("hardline_sessions_total %llu\n", (unsigned long long)sessions_total_.load());
  out += "# HELP hardline_sessions_refused_total Sessions refused at the session cap.\n";
  out += "# TYPE hardline_sessions_refused_total counter\n";
  add("hardline_sessions_refused_total %llu\n", (unsigned long long)sessions_refused_.load());
  out += "# HELP hardline_session_errors_total Sessions closed for a protocol error.\n";
  out += "# TYPE hardline_session_errors_total counter\n";
  add("hardline_session_errors_total %llu\n", (unsigned long long)session_errors_.load());
  out += "# HELP hardline_http_requests_total HTTP responses by status.\n";
  out += "# TYPE hardline_http_requests_total counter\n";
  auto http = http_;
  std::sort(http.begin(), http.end());
  for (const auto& [s, n] : http) add("hardline_http_requests_total{code=\"%d\"} %llu\n", s, (unsigned long long)n);
  out += "# HELP hardline_scenes Scenes by state.\n# TYPE hardline_scenes gauge\n";
  std::map<std::string, int> by_state{{"queued", 0}, {"loading", 0}, {"ready", 0}, {"error", 0}};
  for (const auto& s : scenes) ++by_state[s.state];
  for (const auto& [state, n] : by_state) add("hardline_scenes{state=\"%s\"} %d\n", state.c_str(), n);
  out += "# HELP process_resident_memory_bytes Resident memory size in bytes.\n";
  out += "# TYPE process_resident_memory_bytes gauge\n";
  add("process_resident_memory_bytes %llu\n", (unsigned long long)resident_bytes());
  return out;
}

}  // namespace hardline
