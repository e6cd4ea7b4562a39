// The trace API of issue 15 end to end: a window (?t0=&t1=) and a decimation (?every=) of a
// trace, gzip from the cache of compressed bodies, the samples of diverged and canceled runs
// marked incomplete, and the server's memory while it streams a 1e6-sample trace.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <streambuf>
#include <thread>
#include <tuple>
#include <vector>

#include "api_util.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define SMCSIM_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SMCSIM_TEST_ASAN 1
#endif
#endif

namespace smcsim::testing {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr long kMiB = 1024;  // in KiB, the unit of /proc/<pid>/status

// The paper scenario: 5 s at Ts = 1 ms, 5,001 samples.
constexpr const char* kPaperJob = "{}";

std::string trace_of(const std::string& id, const std::string& query = "") {
  return "/v1/jobs/" + id + "/trace" + query;
}

// --- helpers ------------------------------------------------------------------------------------

std::vector<std::string> split(const std::string& text, char sep) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, sep)) out.push_back(item);
  return out;
}

double to_double(const std::string& text) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  EXPECT_TRUE(ec == std::errc() && end == text.data() + text.size()) << "'" << text << "'";
  return v;
}

// The rows of a trace (a CSV body) as header and values.
struct Csv {
  std::vector<std::string> names;
  std::vector<std::vector<double>> rows;
};

// The channels of a CSV header: each column is the channel's name and unit, "q1_rad" (the
// unit follows the first '_'; no channel name has one).
std::vector<std::string> csv_channels(const std::string& header) {
  std::vector<std::string> names;
  for (const std::string& column : split(header, ',')) {
    const auto at = column.find('_');
    EXPECT_NE(at, std::string::npos) << "'" << column << "' names no unit";
    names.push_back(column.substr(0, at));
  }
  return names;
}

Csv parse_csv(const std::string& body) {
  Csv csv;
  std::istringstream lines(body);
  std::string line;
  if (!std::getline(lines, line)) return csv;
  csv.names = csv_channels(line);
  while (std::getline(lines, line)) {
    std::vector<double> row;
    for (const std::string& field : split(line, ',')) row.push_back(to_double(field));
    csv.rows.push_back(std::move(row));
  }
  return csv;
}

// The indices of `full`'s samples that t0 <= t <= t1 and ?every= keep: the first in the window
// and every `every`-th after it.
std::vector<std::size_t> selected(const json& full, double t0, double t1, std::size_t every) {
  std::vector<std::size_t> rows;
  std::size_t in_window = 0;
  const json& t = full["channels"]["t"];
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double ti = t[i].get<double>();
    if (ti < t0 || ti > t1) continue;
    if (in_window++ % every == 0) rows.push_back(i);
  }
  return rows;
}

// The paths (JSON Pointers) a problem+json names.
std::vector<std::string> problem_paths(const HttpResponse& r) {
  std::vector<std::string> paths;
  const json problem = body_json(r);
  if (!problem.is_object() || !problem.contains("errors")) return paths;
  for (const json& e : problem["errors"]) paths.push_back(e.value("path", ""));
  return paths;
}

std::string inflate_gzip(const std::string& data) {
  z_stream z{};
  if (inflateInit2(&z, 15 + 16) != Z_OK) throw std::runtime_error("inflateInit2 failed");
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  z.avail_in = static_cast<uInt>(data.size());
  std::string out;
  char buffer[65536];
  int rc = Z_OK;
  do {
    z.next_out = reinterpret_cast<Bytef*>(buffer);
    z.avail_out = sizeof buffer;
    rc = inflate(&z, Z_NO_FLUSH);
    if (rc != Z_OK && rc != Z_STREAM_END) break;
    out.append(buffer, sizeof buffer - z.avail_out);
  } while (rc != Z_STREAM_END);
  const bool whole = rc == Z_STREAM_END && z.avail_in == 0;
  inflateEnd(&z);
  if (!whole)
    throw std::runtime_error("not one whole gzip stream (zlib " + std::to_string(rc) + ")");
  return out;
}

// --- a streaming client -------------------------------------------------------------------------
// Reads a response body as it arrives (de-chunked), so that a test can check a trace of hundreds
// of megabytes without holding it, and see when its first byte came.


class StreamedResponse : public std::streambuf {
 public:
  StreamedResponse(int port, const std::string& target) : fd_(connect_loopback(port)) {
    const std::string request = "GET " + target +
                                " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
                                "\r\nConnection: close\r\n\r\n";
    sent_ = Clock::now();
    std::size_t at = 0;
    while (at < request.size()) {
      const ssize_t n = ::send(fd_, request.data() + at, request.size() - at, MSG_NOSIGNAL);
      if (n <= 0) throw std::runtime_error("send failed");
      at += static_cast<std::size_t>(n);
    }
    std::size_t head_end = std::string::npos;
    while ((head_end = raw_.find("\r\n\r\n")) == std::string::npos) {
      if (!receive()) throw std::runtime_error("no response head: '" + raw_.substr(0, 200) + "'");
    }
    head_at_ = Clock::now();
    std::istringstream head(raw_.substr(0, head_end));
    std::string line;
    std::getline(head, line);
    status = std::stoi(line.substr(9, 3));
    while (std::getline(head, line)) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      const auto colon = line.find(':');
      if (colon == std::string::npos) continue;
      std::string name = line.substr(0, colon);
      std::transform(name.begin(), name.end(), name.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      std::string value = line.substr(colon + 1);
      value.erase(0, value.find_first_not_of(' '));
      headers[name] = value;
    }
    pos_ = head_end + 4;
    chunked_ = header("transfer-encoding") == "chunked";
  }
  ~StreamedResponse() override { ::close(fd_); }
  StreamedResponse(const StreamedResponse&) = delete;
  StreamedResponse& operator=(const StreamedResponse&) = delete;

  [[nodiscard]] std::string header(const std::string& lower_name) const {
    const auto it = headers.find(lower_name);
    return it == headers.end() ? "" : it->second;
  }
  /// True once the body has ended as the protocol says it should (the last chunk, or the
  /// connection's end for a body without chunks), not by a reset or a timeout.
  [[nodiscard]] bool ended_cleanly() const { return ended_cleanly_; }
  [[nodiscard]] bool chunked() const { return chunked_; }
  [[nodiscard]] std::size_t body_bytes() const { return body_bytes_; }
  [[nodiscard]] double ms_to_head() const { return ms(head_at_); }
  /// From the request sent to the first body byte received; -1 for an empty body.
  [[nodiscard]] double ms_to_first_byte() const {
    return first_byte_at_ ? ms(*first_byte_at_) : -1.0;
  }
  [[nodiscard]] double ms_to_end() const { return ms(Clock::now()); }

  int status = 0;
  std::map<std::string, std::string> headers;

 protected:
  int_type underflow() override {
    if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
    if (finished_) return traits_type::eof();
    if (!chunked_) {
      if (pos_ == raw_.size() && !receive()) {
        finished_ = ended_cleanly_ = true;  // Connection: close ends the body
        return traits_type::eof();
      }
      return deliver(raw_.size() - pos_);
    }
    if (chunk_left_ == 0) {
      if (after_chunk_) {
        while (raw_.size() - pos_ < 2) {
          if (!receive()) return broken();
        }
        if (raw_.compare(pos_, 2, "\r\n") != 0) return broken();
        pos_ += 2;
        after_chunk_ = false;
      }
      std::size_t eol = std::string::npos;
      while ((eol = raw_.find("\r\n", pos_)) == std::string::npos) {
        if (!receive()) return broken();
      }
      const std::string size_line = raw_.substr(pos_, eol - pos_);
      std::size_t size = 0;
      const auto [end, ec] =
          std::from_chars(size_line.data(), size_line.data() + size_line.size(), size, 16);
      if (ec != std::errc() || end == size_line.data()) return broken();
      pos_ = eol + 2;
      if (size == 0) {
        finished_ = ended_cleanly_ = true;
        return traits_type::eof();
      }
      chunk_left_ = size;
    }
    while (pos_ == raw_.size()) {
      if (!receive()) return broken();
    }
    return deliver(std::min(chunk_left_, raw_.size() - pos_));
  }

 private:
  int_type deliver(std::size_t n) {
    if (!first_byte_at_) first_byte_at_ = Clock::now();
    piece_.assign(raw_, pos_, n);
    pos_ += n;
    body_bytes_ += n;
    if (chunked_) {
      chunk_left_ -= n;
      if (chunk_left_ == 0) after_chunk_ = true;
    }
    setg(piece_.data(), piece_.data(), piece_.data() + piece_.size());
    return traits_type::to_int_type(*gptr());
  }

  int_type broken() {
    finished_ = true;
    return traits_type::eof();
  }

  // Appends what the socket has; false at its end. Waits up to five minutes: of sixteen
  // downloads at once, the server's pool serves eight and the others wait their turn.
  bool receive() {
    if (pos_ > (std::size_t{1} << 20)) {
      raw_.erase(0, pos_);
      pos_ = 0;
    }
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, 300'000) <= 0) return false;
    char buffer[65536];
    const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
    if (n <= 0) return false;
    raw_.append(buffer, static_cast<std::size_t>(n));
    return true;
  }

  double ms(Clock::time_point at) const {
    return std::chrono::duration<double, std::milli>(at - sent_).count();
  }

  int fd_;
  std::string raw_;
  std::size_t pos_ = 0;
  std::string piece_;
  bool chunked_ = false;
  std::size_t chunk_left_ = 0;
  bool after_chunk_ = false;
  bool finished_ = false;
  bool ended_cleanly_ = false;
  std::size_t body_bytes_ = 0;
  Clock::time_point sent_;
  Clock::time_point head_at_;
  std::optional<Clock::time_point> first_byte_at_;
};

// What a trace body held, counted as it streamed past.
struct TraceCount {
  bool parsed = false;                        // a whole JSON document / CSV with a header
  std::string error;                          // why not
  std::vector<std::string> names;             // channels, in the body's order
  std::map<std::string, std::size_t> values;  // per channel
  std::optional<double> first_t;
  std::optional<double> last_t;
  std::int64_t samples_field = -1;     // JSON "samples"
  std::optional<bool> complete_field;  // JSON "complete"
  std::size_t lines = 0;               // CSV, header included
};

// A strict JSON reader (RFC 8259 values: objects, arrays, strings, numbers, literals) over a
// streamed body, counting the numbers of each array in "channels". Hand-written rather than
// nlohmann's SAX parser: in the Debug sanitizer build that costs the client more CPU than the
// server spends, and the two share two cores.
class JsonScan {
 public:
  JsonScan(std::streambuf& in, TraceCount& count) : in_(in), count_(count) {}

  bool document() {
    ws();
    if (!value(0, "", nullptr, false)) return false;
    ws();
    if (peek() != kEnd) return fail("bytes after the document");
    return true;
  }

 private:
  static constexpr int kEnd = std::char_traits<char>::eof();
  int peek() { return in_.sgetc(); }
  int get() {
    ++at_;
    return in_.sbumpc();
  }
  bool fail(const std::string& why) {
    if (count_.error.empty()) count_.error = why + " at byte " + std::to_string(at_);
    return false;
  }
  void ws() {
    for (int c = peek(); c == ' ' || c == '\n' || c == '\r' || c == '\t'; c = peek()) get();
  }
  bool expect(char c) {
    if (get() != c) return fail(std::string("expected '") + c + "'");
    return true;
  }

  // depth: of the container holding this value (0: the document); top: the top-level key it is
  // under; channel: the channel whose array holds it; counted: an element of that array.
  bool value(int depth, const std::string& top, const std::string* channel, bool counted) {
    const int c = peek();
    if (c == '{') return object(depth + 1, top);
    if (c == '[') return array(depth + 1, top, channel);
    if (c == '"') return string(nullptr);
    if (c == 't' || c == 'f' || c == 'n') {
      const bool is_true = c == 't';
      if (!literal(c == 't' ? "true" : c == 'f' ? "false" : "null")) return false;
      if (depth == 1 && top == "complete" && c != 'n') count_.complete_field = is_true;
      return true;
    }
    double v = 0.0;
    if (!number(v)) return false;
    if (counted) {
      ++count_.values[*channel];
      if (*channel == "t") {
        if (!count_.first_t) count_.first_t = v;
        count_.last_t = v;
      }
    } else if (depth == 1 && top == "samples") {
      count_.samples_field = static_cast<std::int64_t>(v);
    }
    return true;
  }

  bool object(int depth, const std::string& top) {
    get();  // '{'
    ws();
    if (peek() == '}') return get() == '}';
    while (true) {
      std::string key;
      ws();
      if (peek() != '"') return fail("expected a key");
      if (!string(&key)) return false;
      ws();
      if (!expect(':')) return false;
      ws();
      const std::string* channel = nullptr;
      std::string child_top = top;
      if (depth == 1) child_top = key;
      if (depth == 2 && top == "channels") {
        count_.names.push_back(key);
        count_.values[key] = 0;
        channel = &count_.names.back();
      }
      if (!value(depth, child_top, channel, false)) return false;
      ws();
      const int c = get();
      if (c == '}') return true;
      if (c != ',') return fail("expected ',' or '}'");
    }
  }

  bool array(int depth, const std::string& top, const std::string* channel) {
    get();  // '['
    ws();
    if (peek() == ']') return get() == ']';
    const bool counted = channel != nullptr && depth == 3;
    while (true) {
      ws();
      if (!value(depth, top, channel, counted)) return false;
      ws();
      const int c = get();
      if (c == ']') return true;
      if (c != ',') return fail("expected ',' or ']'");
    }
  }

  bool string(std::string* out) {
    get();  // '"'
    while (true) {
      const int c = get();
      if (c == kEnd) return fail("unterminated string");
      if (c == '"') return true;
      if (c < 0x20) return fail("control character in a string");
      if (c == '\\') {
        const int e = get();
        if (e == 'u') {
          for (int i = 0; i < 4; ++i) {
            if (!std::isxdigit(get())) return fail("bad \\u escape");
          }
          continue;
        }
        if (std::string_view("\"\\/bfnrt").find(static_cast<char>(e)) == std::string_view::npos) {
          return fail("bad escape");
        }
      }
      if (out) out->push_back(static_cast<char>(c));
    }
  }

  bool literal(const char* word) {
    for (const char* w = word; *w; ++w) {
      if (get() != *w) return fail(std::string("expected ") + word);
    }
    return true;
  }

  // -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?
  bool number(double& v) {
    char text[64];
    std::size_t n = 0;
    const auto take = [&] {
      const int c = get();
      if (n < sizeof text) text[n++] = static_cast<char>(c);
    };
    const auto digits = [&] {
      if (!std::isdigit(peek())) return false;
      while (std::isdigit(peek())) take();
      return true;
    };
    if (peek() == '-') take();
    if (peek() == '0') {
      take();
    } else if (!digits()) {
      return fail("expected a value");
    }
    if (peek() == '.') {
      take();
      if (!digits()) return fail("expected digits after '.'");
    }
    if (peek() == 'e' || peek() == 'E') {
      take();
      if (peek() == '+' || peek() == '-') take();
      if (!digits()) return fail("expected an exponent");
    }
    if (n == sizeof text) return fail("number too long");
    const auto [end, ec] = std::from_chars(text, text + n, v);
    if (ec != std::errc() || end != text + n) return fail("number out of range");
    return true;
  }

  std::streambuf& in_;
  TraceCount& count_;
  std::size_t at_ = 0;
};

TraceCount count_json(std::streambuf& in) {
  TraceCount count;
  count.names.reserve(32);  // channel pointers into it stay valid
  count.parsed = JsonScan(in, count).document();
  return count;
}

// Counts lines; every row must have as many fields as the header, and end with a newline.
TraceCount count_csv(std::streambuf& buf) {
  std::istream in(&buf);
  TraceCount count;
  std::string line;
  if (!std::getline(in, line)) {
    count.error = "empty body";
    return count;
  }
  count.names = csv_channels(line);
  count.lines = 1;
  const auto commas = static_cast<std::ptrdiff_t>(count.names.size()) - 1;
  std::string first;
  std::string last;
  bool ended = true;
  while (std::getline(in, line)) {
    ended = !in.eof();
    ++count.lines;
    if (std::count(line.begin(), line.end(), ',') != commas) {
      count.error = "line " + std::to_string(count.lines) + " has the wrong number of fields";
      return count;
    }
    if (count.lines == 2) first = line;
    last.swap(line);
  }
  if (!ended) {
    count.error = "the last line has no newline";
    return count;
  }
  for (const std::string& n : count.names) count.values[n] = count.lines - 1;
  const auto t_at = std::find(count.names.begin(), count.names.end(), "t");
  if (t_at != count.names.end() && count.lines > 1) {
    const auto column = static_cast<std::size_t>(t_at - count.names.begin());
    count.first_t = to_double(split(first, ',')[column]);
    count.last_t = to_double(split(last, ',')[column]);
  }
  count.parsed = true;
  return count;
}

struct Download {
  Download(std::string q, bool is_csv, std::size_t n)
      : query(std::move(q)), csv(is_csv), channels(n) {}
  std::string query;
  bool csv = false;
  std::size_t channels = 0;  // how many the query asks for
  // results
  int status = 0;
  bool chunked = false;
  bool ended_cleanly = false;
  std::string trace_complete;
  std::size_t bytes = 0;
  double ms_first_byte = -1.0;
  double ms_total = 0.0;
  TraceCount count;
  std::string failure;
};

void run_download(int port, const std::string& id, Download& d) {
  try {
    StreamedResponse response(port, trace_of(id, d.query));
    d.status = response.status;
    d.chunked = response.chunked();
    d.trace_complete = response.header("x-trace-complete");
    d.count = d.csv ? count_csv(response) : count_json(response);
    // Drain anything left so that the transfer's end is seen.
    char sink[65536];
    while (response.sgetn(sink, sizeof sink) > 0) {
    }
    d.ended_cleanly = response.ended_cleanly();
    d.bytes = response.body_bytes();
    d.ms_first_byte = response.ms_to_first_byte();
    d.ms_total = response.ms_to_end();
  } catch (const std::exception& e) {
    d.failure = e.what();
  }
}

// --- the server's memory ------------------------------------------------------------------------

long status_kib(pid_t pid, const std::string& field) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind(field + ":", 0) == 0) return std::stol(line.substr(field.size() + 1));
  }
  return -1;
}

// Resets VmHWM to the current VmRSS (clear_refs "5", Linux >= 4.0); false where not allowed.
bool reset_peak(pid_t pid) {
  std::ofstream clear("/proc/" + std::to_string(pid) + "/clear_refs");
  clear << "5";
  clear.flush();
  return static_cast<bool>(clear);
}

// Polls VmRSS while downloads run; the peak is the larger of the polls and the kernel's VmHWM.
class RssWatch {
 public:
  explicit RssWatch(pid_t pid) : pid_(pid) {
    peak_reset_ = reset_peak(pid);
    start_ = status_kib(pid, "VmRSS");
    polled_max_ = start_;
    thread_ = std::thread([this] {
      while (!stop_) {
        polled_max_ = std::max(polled_max_.load(), status_kib(pid_, "VmRSS"));
        std::this_thread::sleep_for(std::chrono::milliseconds(2));  // polling interval
      }
    });
  }
  ~RssWatch() { finish(); }
  RssWatch(const RssWatch&) = delete;
  RssWatch& operator=(const RssWatch&) = delete;

  void finish() {
    if (thread_.joinable()) {
      stop_ = true;
      thread_.join();
      hwm_ = peak_reset_ ? status_kib(pid_, "VmHWM") : -1;
      end_ = status_kib(pid_, "VmRSS");
    }
  }
  [[nodiscard]] long start() const { return start_; }
  [[nodiscard]] long end() const { return end_; }
  [[nodiscard]] long polled_max() const { return polled_max_; }
  [[nodiscard]] long hwm() const { return hwm_; }
  [[nodiscard]] long peak() const { return std::max(polled_max_.load(), hwm_); }

 private:
  pid_t pid_;
  bool peak_reset_ = false;
  long start_ = -1;
  long end_ = -1;
  long hwm_ = -1;
  std::atomic<long> polled_max_{-1};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

std::string mib(long kib) {
  std::ostringstream out;
  out.precision(1);
  out << std::fixed << static_cast<double>(kib) / 1024.0 << " MiB";
  return out.str();
}

// --- fixture ------------------------------------------------------------------------------------

class TraceApi : public ::testing::Test {
 protected:
  void SetUp() override { start(); }
  void start(std::vector<std::string> extra = {}, std::map<std::string, std::string> env = {}) {
    server_.reset();
    std::vector<std::string> args{"--db", dir_.path() + "/smcsim.db"};
    args.insert(args.end(), extra.begin(), extra.end());
    server_ = std::make_unique<ServerProcess>(args, env);
  }
  int port() const { return server_->port(); }
  HttpResponse get(const std::string& target, const std::map<std::string, std::string>& h = {}) {
    return http(port(), "GET", target, "", h);
  }
  std::string paper_job() {
    const std::string id = submit(port(), kPaperJob);
    const json done = wait_for(port(), id);
    EXPECT_EQ(done["status"], "succeeded") << done.dump();
    EXPECT_EQ(done["samples"], 5001);
    return id;
  }
  // The JSON trace of a run that stopped early: 200, marked incomplete by its header and its
  // body, with the job's `samples` samples.
  static json expect_incomplete(const HttpResponse& r, std::int64_t samples) {
    EXPECT_EQ(r.status, 200) << r.body;
    EXPECT_EQ(r.header("x-trace-complete"), "false");
    const json trace = body_json(r);
    EXPECT_EQ(trace["complete"], false);
    EXPECT_EQ(trace["samples"], samples);
    EXPECT_EQ(trace["channels"]["t"].size(), static_cast<std::size_t>(samples));
    return trace;
  }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
};

// --- 1. window and decimation -------------------------------------------------------------------

TEST_F(TraceApi, AWindowAndADecimationSelectTheSamplesAsked) {
  const std::string id = paper_job();
  const HttpResponse whole = get(trace_of(id));
  ASSERT_EQ(whole.status, 200);
  const json full = body_json(whole);
  ASSERT_EQ(full["samples"], 5001);
  ASSERT_EQ(full["channels"].size(), 17u);
  EXPECT_EQ(full["complete"], true);
  EXPECT_EQ(whole.header("x-trace-complete"), "true");

  struct Case {
    std::string query;
    double t0, t1;
    std::size_t every;
    std::size_t samples;  // as the issue counts them
  };
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<Case> cases = {
      {"t0=1&t1=1.01", 1.0, 1.01, 1, 11},          // ten periods at full rate, both ends in
      {"every=10", -inf, inf, 10, 501},            // 0, 0.01, ..., 5
      {"t0=1&t1=2&every=100", 1.0, 2.0, 100, 11},  // 1, 1.1, ..., 2
      {"t0=4.5", 4.5, inf, 1, 501},                // to the end
      {"t1=0.5&every=7", -inf, 0.5, 7, 72},        // from the start: 0, 7, ..., 497 ms
      {"t0=2.5&t1=2.5", 2.5, 2.5, 1, 1},           // one instant
      {"t0=-3&t1=1e9&every=1000000", -3.0, 1e9, 1000000, 1},  // the largest every: t = 0 only
      {"t0=6&t1=7", 6.0, 7.0, 1, 0},                          // past the end: nothing, not an error
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.query);
    const std::vector<std::size_t> rows = selected(full, c.t0, c.t1, c.every);
    EXPECT_EQ(rows.size(), c.samples);

    const HttpResponse r = get(trace_of(id, "?" + c.query));
    ASSERT_EQ(r.status, 200) << r.body;
    EXPECT_EQ(r.header("x-trace-complete"), "true");
    const json part = body_json(r);
    ASSERT_TRUE(part.is_object()) << r.body.substr(0, 200);
    EXPECT_EQ(part["job"], id);
    EXPECT_EQ(part["complete"], true);
    EXPECT_EQ(part["samples"], rows.size());
    ASSERT_EQ(part["channels"].size(), 17u);
    for (const auto& [name, values] : full["channels"].items()) {
      ASSERT_EQ(part["channels"][name].size(), rows.size()) << name;
      for (std::size_t k = 0; k < rows.size(); ++k) {
        // Exactly the stored doubles, not values near them.
        ASSERT_EQ(part["channels"][name][k].get<double>(), values[rows[k]].get<double>())
            << name << " sample " << k;
      }
    }
    if (c.query == "t0=1&t1=1.01") {
      EXPECT_EQ(part["channels"]["t"].front(), 1.0);
      EXPECT_EQ(part["channels"]["t"].back(), 1.01);
    }

    // CSV: the same rows, value for value.
    const HttpResponse text = get(trace_of(id, "?format=csv&" + c.query));
    ASSERT_EQ(text.status, 200);
    EXPECT_TRUE(text.header("content-type").starts_with("text/csv"));
    EXPECT_EQ(text.header("x-trace-complete"), "true");
    const Csv csv = parse_csv(text.body);
    ASSERT_EQ(csv.names.size(), 17u);
    ASSERT_EQ(csv.rows.size(), rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      ASSERT_EQ(csv.rows[k].size(), 17u);
      for (std::size_t c2 = 0; c2 < csv.names.size(); ++c2) {
        ASSERT_EQ(csv.rows[k][c2], part["channels"][csv.names[c2]][k].get<double>())
            << csv.names[c2] << " row " << k;
      }
    }
  }

  // Channels combine with a window: in the order asked.
  const HttpResponse some = get(trace_of(id, "?format=csv&channels=tau1,t&t0=1&t1=1.01&every=5"));
  ASSERT_EQ(some.status, 200);
  const Csv csv = parse_csv(some.body);
  EXPECT_EQ(csv.names, (std::vector<std::string>{"tau1", "t"}));
  ASSERT_EQ(csv.rows.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(csv.rows[k][0], full["channels"]["tau1"][1000 + 5 * k].get<double>());
    EXPECT_EQ(csv.rows[k][1], full["channels"]["t"][1000 + 5 * k].get<double>());
  }
}

// Past kWholeValues (samples x channels asked) the answer is streamed, one pass over the trace
// per JSON channel: each pass selects the same samples.
TEST_F(TraceApi, AWindowAndADecimationOfAStreamedTraceSelectTheSamplesAsked) {
  const std::string id =
      submit(port(), R"({"name": "150 s", "simulation": {"duration": 150, "substeps": 1}})");
  // 150,001 samples take 15-30 s of a core in the Debug sanitizer build; beside the 1e6-sample
  // test's downloads the worker (nice 10) gets a small share of the two cores, and the default
  // 120 s was not enough (a deadline, not a pause; its ctest TIMEOUT is 900 s).
  const json job =
      wait_for(port(), id, {"succeeded", "failed", "canceled"}, std::chrono::seconds(300));
  ASSERT_EQ(job["status"], "succeeded") << job.dump();
  ASSERT_EQ(job["samples"], 150'001);
  // 150,001 x 2 values: streamed.
  const HttpResponse whole = get(trace_of(id, "?channels=t,q1"));
  ASSERT_EQ(whole.status, 200);
  EXPECT_EQ(whole.header("transfer-encoding"), "chunked");
  const json full = body_json(whole);
  ASSERT_EQ(full["samples"], 150'001);

  for (const auto& [query, t0, t1, every] :
       std::vector<std::tuple<std::string, double, double, std::size_t>>{
           {"t0=100&t1=100.01&every=2", 100.0, 100.01, 2},  // 100, 100.002, ..., 100.01
           {"every=1000", -INFINITY, INFINITY, 1000},       // 0, 1, ..., 150
           {"t0=149.9995", 149.9995, INFINITY, 1}}) {       // the last half millisecond
    SCOPED_TRACE(query);
    const std::vector<std::size_t> rows = selected(full, t0, t1, every);
    EXPECT_FALSE(rows.empty());
    const HttpResponse r = get(trace_of(id, "?channels=t,q1&" + query));
    ASSERT_EQ(r.status, 200);
    EXPECT_EQ(r.header("transfer-encoding"), "chunked");
    EXPECT_EQ(r.header("x-trace-complete"), "true");
    const json part = body_json(r);
    ASSERT_TRUE(part.is_object());
    EXPECT_EQ(part["complete"], true);
    EXPECT_EQ(part["samples"], rows.size());
    for (const std::string name : {"t", "q1"}) {
      ASSERT_EQ(part["channels"][name].size(), rows.size()) << name;
      for (std::size_t k = 0; k < rows.size(); ++k) {
        ASSERT_EQ(part["channels"][name][k].get<double>(),
                  full["channels"][name][rows[k]].get<double>())
            << name << " sample " << k;
      }
    }
    const HttpResponse text = get(trace_of(id, "?format=csv&channels=t,q1&" + query));
    ASSERT_EQ(text.status, 200);
    EXPECT_EQ(text.header("transfer-encoding"), "chunked");
    const Csv csv = parse_csv(text.body);
    ASSERT_EQ(csv.rows.size(), rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      ASSERT_EQ(csv.rows[k][0], part["channels"]["t"][k].get<double>());
      ASSERT_EQ(csv.rows[k][1], part["channels"]["q1"][k].get<double>());
    }
  }
  const json part = body_json(get(trace_of(id, "?channels=t&t0=100&t1=100.01&every=2")));
  ASSERT_EQ(part["samples"], 6);
  for (std::size_t k = 0; k < 6; ++k) {
    EXPECT_EQ(part["channels"]["t"][k].get<double>(), static_cast<double>(100'000 + 2 * k) * 0.001);
  }
}

// A streamed JSON answer holds the channels that fit in 262,144 values beside the one it
// writes, so 20,001 samples of 17 channels take two passes; whichever channels a pass held or
// wrote, each is the CSV's column, value for value.
TEST_F(TraceApi, AStreamedJsonAnswerIsTheCsvChannelByChannel) {
  const std::string id = submit(port(), R"({"name": "20 s", "simulation": {"duration": 20}})");
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "succeeded") << job.dump();
  ASSERT_EQ(job["samples"], 20'001);
  for (const std::string query : {"", "?every=3", "?t0=5&t1=6", "?channels=tau2,t,s1,q1"}) {
    SCOPED_TRACE(query);
    const std::string sep = query.empty() ? "?" : "&";
    const HttpResponse text = get(trace_of(id, query + sep + "format=csv"));
    ASSERT_EQ(text.status, 200);
    const Csv csv = parse_csv(text.body);
    ASSERT_FALSE(csv.rows.empty());
    const HttpResponse r = get(trace_of(id, query));
    ASSERT_EQ(r.status, 200);
    if (query.empty()) {
      EXPECT_EQ(r.header("transfer-encoding"), "chunked") << "340,017 values are streamed";
    }
    const json body = body_json(r);
    ASSERT_TRUE(body.is_object()) << r.body.substr(0, 200);
    EXPECT_EQ(body["samples"], csv.rows.size());
    ASSERT_EQ(body["channels"].size(), csv.names.size());
    for (std::size_t c = 0; c < csv.names.size(); ++c) {
      const json& column = body["channels"][csv.names[c]];
      ASSERT_EQ(column.size(), csv.rows.size()) << csv.names[c];
      for (std::size_t k = 0; k < csv.rows.size(); ++k) {
        ASSERT_EQ(column[k].get<double>(), csv.rows[k][c]) << csv.names[c] << " sample " << k;
      }
    }
  }
}

TEST_F(TraceApi, AnInvalidWindowOrDecimationIs400NamingTheParameter) {
  const std::string id = paper_job();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"t0=abc", "/t0"},     {"t0=nan", "/t0"},           {"t0=", "/t0"},
      {"t0=1s", "/t0"},      {"t1=inf", "/t1"},           {"t1=-inf&t0=0", "/t1"},
      {"t1=1e400", "/t1"},   {"t0=2&t1=1", "/t0"},        {"t0=2&t1=1", "/t1"},
      {"every=0", "/every"}, {"every=1.5", "/every"},     {"every=-3", "/every"},
      {"every=", "/every"},  {"every=1000001", "/every"}, {"every=ten", "/every"},
  };
  for (const auto& [query, pointer] : cases) {
    for (const std::string format : {"", "format=csv&"}) {
      SCOPED_TRACE(format + query);
      const HttpResponse r = get(trace_of(id, "?" + format + query));
      EXPECT_EQ(r.status, 400) << r.body;
      EXPECT_EQ(r.header("content-type"), "application/problem+json");
      const std::vector<std::string> paths = problem_paths(r);
      EXPECT_NE(std::find(paths.begin(), paths.end(), pointer), paths.end()) << r.body;
    }
  }
  // The bounds themselves are valid.
  EXPECT_EQ(get(trace_of(id, "?every=1")).status, 200);
  EXPECT_EQ(get(trace_of(id, "?every=1000000")).status, 200);
  EXPECT_EQ(get(trace_of(id, "?t0=1&t1=1")).status, 200);
}

// --- 2. gzip
// --------------------------------------------------------------------------------------

TEST_F(TraceApi, GzipIsServedFromTheCacheAndInflatesToTheIdentityBody) {
  const std::string id = paper_job();
  for (const std::string query : {"", "?format=csv", "?channels=t,q1&every=3"}) {
    SCOPED_TRACE(query);
    const HttpResponse identity = get(trace_of(id, query));
    ASSERT_EQ(identity.status, 200);
    EXPECT_EQ(identity.header("content-encoding"), "");
    EXPECT_NE(identity.header("vary").find("Accept-Encoding"), std::string::npos);
    const std::string etag = identity.header("etag");
    ASSERT_TRUE(etag.size() > 2 && etag.front() == '"' && etag.back() == '"') << etag;

    const HttpResponse gz = get(trace_of(id, query), {{"Accept-Encoding", "gzip"}});
    ASSERT_EQ(gz.status, 200);
    EXPECT_EQ(gz.header("content-encoding"), "gzip");
    EXPECT_NE(gz.header("vary").find("Accept-Encoding"), std::string::npos);
    const std::string gz_etag = gz.header("etag");
    EXPECT_EQ(gz_etag, etag.substr(0, etag.size() - 1) + "-gz\"");
    EXPECT_EQ(gz.header("content-type"), identity.header("content-type"));
    EXPECT_EQ(gz.header("x-trace-complete"), "true");
    EXPECT_LT(gz.body.size(), identity.body.size() / 2);
    EXPECT_EQ(inflate_gzip(gz.body), identity.body);

    // Cached: the very same bytes again.
    const HttpResponse again =
        get(trace_of(id, query), {{"Accept-Encoding", "deflate, gzip;q=0.5"}});
    ASSERT_EQ(again.status, 200);
    EXPECT_EQ(again.header("etag"), gz_etag);
    EXPECT_TRUE(again.body == gz.body);

    // Either validator answers 304, with or without gzip asked for. The 304 names the form the
    // client holds and varies as the 200 does (RFC 9110 15.4.5): a cache picks the stored
    // response to refresh by that validator (RFC 9111 4.3.4), and one holding the gzip form
    // could not match a 304 that named the identity form.
    for (const std::string& tag : {gz_etag, etag}) {
      for (const std::string accept : {"gzip", ""}) {
        std::map<std::string, std::string> h{{"If-None-Match", tag}};
        if (!accept.empty()) h["Accept-Encoding"] = accept;
        const HttpResponse r = get(trace_of(id, query), h);
        EXPECT_EQ(r.status, 304) << tag << " " << accept;
        EXPECT_TRUE(r.body.empty());
        EXPECT_EQ(r.header("etag"), tag) << accept;
        EXPECT_NE(r.header("vary").find("Accept-Encoding"), std::string::npos) << tag << accept;
      }
    }
    // Holding both forms: the one this request would be answered with.
    const std::string both = etag + ", " + gz_etag;
    EXPECT_EQ(get(trace_of(id, query), {{"If-None-Match", both}, {"Accept-Encoding", "gzip"}})
                  .header("etag"),
              gz_etag);
    EXPECT_EQ(get(trace_of(id, query), {{"If-None-Match", both}}).header("etag"), etag);
    EXPECT_EQ(get(trace_of(id, query), {{"If-None-Match", "\"other\""}}).status, 200);

    // Refused or not offered: identity.
    for (const std::string accept : {"gzip;q=0", "identity", "br", "gzip; q=0.000, identity"}) {
      const HttpResponse r = get(trace_of(id, query), {{"Accept-Encoding", accept}});
      ASSERT_EQ(r.status, 200) << accept;
      EXPECT_EQ(r.header("content-encoding"), "") << accept;
      EXPECT_EQ(r.header("etag"), etag) << accept;
      EXPECT_TRUE(r.body == identity.body) << accept;
    }
  }

  // A plot too.
  const std::string plot = "/v1/jobs/" + id + "/plots/joints.svg";
  const HttpResponse svg = get(plot);
  ASSERT_EQ(svg.status, 200);
  EXPECT_EQ(svg.header("content-encoding"), "");
  const HttpResponse svg_gz = get(plot, {{"Accept-Encoding", "gzip, deflate"}});
  ASSERT_EQ(svg_gz.status, 200);
  EXPECT_EQ(svg_gz.header("content-encoding"), "gzip");
  EXPECT_TRUE(svg_gz.header("content-type").starts_with("image/svg+xml"));
  EXPECT_NE(svg_gz.header("vary").find("Accept-Encoding"), std::string::npos);
  EXPECT_TRUE(svg_gz.header("etag").ends_with("-gz\"")) << svg_gz.header("etag");
  EXPECT_EQ(inflate_gzip(svg_gz.body), svg.body);
  const HttpResponse svg_304 =
      get(plot, {{"Accept-Encoding", "gzip"}, {"If-None-Match", svg_gz.header("etag")}});
  EXPECT_EQ(svg_304.status, 304);
  EXPECT_EQ(svg_304.header("etag"), svg_gz.header("etag"));
}

// --- 3. incomplete traces -----------------------------------------------------------------------

TEST_F(TraceApi, ADivergedJobServesTheSamplesItHasMarkedIncomplete) {
  // Computed torque with these gains at Ts = 10 ms is unstable.
  const std::string id = submit(port(), kDivergingJob);
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "failed") << job.dump();
  EXPECT_NE(job.dump().find("diverged"), std::string::npos) << job.dump();
  const std::int64_t samples = job["samples"].get<std::int64_t>();
  EXPECT_GT(samples, 0);
  EXPECT_LT(samples, 501);  // 5 s at 10 ms in full

  const HttpResponse r = get(trace_of(id));
  const json trace = expect_incomplete(r, samples);
  EXPECT_LT(trace["channels"]["t"].back().get<double>(), 5.0);
  for (const auto& [name, values] : trace["channels"].items()) {
    for (const json& v : values) ASSERT_TRUE(v.is_number()) << name;  // finite, as JSON says
  }

  const HttpResponse csv = get(trace_of(id, "?format=csv&channels=t,q1"));
  ASSERT_EQ(csv.status, 200);
  EXPECT_EQ(csv.header("x-trace-complete"), "false");
  EXPECT_EQ(parse_csv(csv.body).rows.size(), static_cast<std::size_t>(samples));
  // A window of an incomplete trace is still incomplete.
  const HttpResponse window = get(trace_of(id, "?t0=0&t1=0.05"));
  ASSERT_EQ(window.status, 200);
  EXPECT_EQ(window.header("x-trace-complete"), "false");
  EXPECT_EQ(body_json(window)["complete"], false);
  // gzip'd, the header stays.
  const HttpResponse gz = get(trace_of(id), {{"Accept-Encoding", "gzip"}});
  ASSERT_EQ(gz.status, 200);
  EXPECT_EQ(gz.header("x-trace-complete"), "false");
  EXPECT_EQ(inflate_gzip(gz.body), r.body);
}

TEST_F(TraceApi, AnUnfinishedJobIs409AndACanceledOneServesItsSamplesIncomplete) {
  start({"--workers", "1"});
  // Long and recorded at every period: 100 s at Ts = 1 ms, 1000 RK4 steps a period (1e8 RK4
  // steps: tens of seconds even in a Release build; it is canceled at its start).
  const std::string running =
      submit(port(), R"({"name": "long", "simulation": {"duration": 100, "substeps": 1000}})");
  const std::string queued = submit(port(), kQuickJob);
  ASSERT_TRUE(wait_until([&] {
    const json j = get_job(port(), running);
    return j.value("status", "") == "running" && j.value("progress", 0.0) > 0.0;
  }));

  for (const std::string& id : {running, queued}) {
    const HttpResponse r = get(trace_of(id));
    EXPECT_EQ(r.status, 409) << r.body;
    EXPECT_EQ(r.header("retry-after"), "1");
    EXPECT_EQ(r.header("content-type"), "application/problem+json");
  }

  // Canceled while queued: no sample, so 409 still, and nothing to retry for.
  EXPECT_EQ(http(port(), "DELETE", "/v1/jobs/" + queued).status, 200);
  const HttpResponse none = get(trace_of(queued));
  EXPECT_EQ(none.status, 409) << none.body;
  EXPECT_EQ(none.header("retry-after"), "");

  // Canceled while running: the samples up to there.
  EXPECT_EQ(http(port(), "DELETE", "/v1/jobs/" + running).status, 202);
  const json job = wait_for(port(), running);
  ASSERT_EQ(job["status"], "canceled") << job.dump();
  const std::int64_t samples = job["samples"].get<std::int64_t>();
  ASSERT_GT(samples, 0) << job.dump();
  EXPECT_LT(samples, 100'001);
  const json trace = expect_incomplete(get(trace_of(running)), samples);
  EXPECT_EQ(trace["channels"]["t"].front(), 0.0);
  // The job says how far it got and what it measured up to there, marked incomplete; the
  // job canceled while queued has nothing of the kind.
  EXPECT_EQ(job["complete"], false);
  EXPECT_NEAR(job["progress"].get<double>(), trace["channels"]["t"].back().get<double>() / 100.0,
              1e-12);
  EXPECT_TRUE(job["metrics"].is_object()) << job.dump();
  const json never = get_job(port(), queued);
  EXPECT_TRUE(never["complete"].is_null());
  EXPECT_EQ(never["progress"], 0.0);
  EXPECT_TRUE(never["metrics"].is_null());
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + queued + "/plots/joints.svg").status, 409);
  const HttpResponse csv = get(trace_of(running, "?format=csv"));
  ASSERT_EQ(csv.status, 200);
  EXPECT_EQ(csv.header("x-trace-complete"), "false");
  EXPECT_EQ(parse_csv(csv.body).rows.size(), static_cast<std::size_t>(samples));
}

// A sweep point's trace is simulated again: the same query parameters apply.
TEST_F(TraceApi, ASweepPointsTraceTakesTheSameWindowAndDecimation) {
  const std::string id = submit_sweep(port(), R"({"mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller/tau0": [50, 100]}})");
  ASSERT_EQ(wait_for_sweep(port(), id)["status"], "succeeded");
  const std::string point = "/v1/sweeps/" + id + "/points/1/trace";
  const json full = body_json(get(point));
  ASSERT_EQ(full["samples"], 501);
  const HttpResponse r = get(point + "?t0=0.1&t1=0.2&every=4");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.header("x-trace-complete"), "true");
  const json part = body_json(r);
  const std::vector<std::size_t> rows = selected(full, 0.1, 0.2, 4);
  ASSERT_EQ(part["samples"], rows.size());
  for (const auto& [name, values] : full["channels"].items()) {
    ASSERT_EQ(part["channels"][name].size(), rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      EXPECT_EQ(part["channels"][name][k], values[rows[k]]) << name;
    }
  }
  EXPECT_EQ(problem_paths(get(point + "?every=0")), std::vector<std::string>{"/every"});
}

// --- 4. streaming a 1e6-sample trace ------------------------------------------------------------

constexpr std::size_t kMillion = 1'000'000;

void expect_whole(const Download& d) {
  SCOPED_TRACE(d.query);
  EXPECT_EQ(d.failure, "");
  EXPECT_EQ(d.status, 200);
  EXPECT_TRUE(d.chunked) << "a 1e6-sample trace is streamed";
  EXPECT_TRUE(d.ended_cleanly) << "the transfer ended early, after " << d.bytes << " bytes";
  EXPECT_EQ(d.trace_complete, "true");
  EXPECT_TRUE(d.count.parsed) << d.count.error;
  EXPECT_EQ(d.count.names.size(), d.channels);
  EXPECT_EQ(d.count.values.size(), d.channels);
  for (const auto& [name, n] : d.count.values) EXPECT_EQ(n, kMillion) << name;
  if (d.csv) {
    EXPECT_EQ(d.count.lines, kMillion + 1);
  } else {
    EXPECT_EQ(d.count.samples_field, static_cast<std::int64_t>(kMillion));
    EXPECT_EQ(d.count.complete_field, std::optional<bool>(true));
  }
  if (std::find(d.count.names.begin(), d.count.names.end(), "t") != d.count.names.end()) {
    EXPECT_EQ(d.count.first_t, std::optional<double>(0.0));
    EXPECT_EQ(d.count.last_t, std::optional<double>(static_cast<double>(kMillion - 1) * 0.001));
  }
}

struct Phase {
  long baseline = 0;  // the idle server's VmRSS after its restart, KiB
  long start = 0;     // VmRSS as this phase began
  long peak = 0;      // max(polled VmRSS, VmHWM)
  long polled = 0;
  long hwm = 0;
  long end = 0;
  double seconds = 0;
  [[nodiscard]] long growth() const { return peak - baseline; }
};

Phase download_all(const ServerProcess& server, const std::string& id,
                   std::vector<Download>& downloads, long baseline) {
  Phase phase;
  phase.baseline = baseline;
  const auto began = Clock::now();
  RssWatch watch(server.pid());
  std::vector<std::thread> threads;
  for (Download& d : downloads) {
    threads.emplace_back([&server, &id, &d] { run_download(server.port(), id, d); });
  }
  for (std::thread& t : threads) t.join();
  watch.finish();
  phase.start = watch.start();
  phase.peak = watch.peak();
  phase.polled = watch.polled_max();
  phase.hwm = watch.hwm();
  phase.end = watch.end();
  phase.seconds = std::chrono::duration<double>(Clock::now() - began).count();
  return phase;
}

void report(const std::string& name, const Phase& p, std::size_t downloads) {
  std::cout << "[ rss      ] " << name << ": " << downloads << " download(s) in " << p.seconds
            << " s; VmRSS baseline " << mib(p.baseline) << ", at start " << mib(p.start)
            << ", peak " << mib(p.peak) << " (polled " << mib(p.polled) << ", VmHWM " << mib(p.hwm)
            << "), at end " << mib(p.end) << "; growth " << mib(p.growth()) << std::endl;
  ::testing::Test::RecordProperty(name + "_growth_kib", std::to_string(p.growth()));
  ::testing::Test::RecordProperty(name + "_peak_kib", std::to_string(p.peak));
  ::testing::Test::RecordProperty(name + "_seconds", std::to_string(p.seconds));
}

// ASan keeps freed memory in a quarantine (256 MiB by default) before reusing it, to catch
// use after free: a server streaming ~100 MB of short-lived buffers per pass of the trace fills
// it, and its RSS grows by the quarantine, not by what the server holds (measured: 299 MiB for
// the first download, 256 of them quarantine). The server of this test gets a small
// quarantine so that RSS measures the server; it still detects a use of recently freed memory.
std::map<std::string, std::string> measurable_env() {
#ifdef SMCSIM_TEST_ASAN
  const char* inherited = std::getenv("ASAN_OPTIONS");
  return {{"ASAN_OPTIONS", std::string(inherited ? inherited : "") +
                               ":quarantine_size_mb=4:thread_local_quarantine_size_kb=256"}};
#else
  return {};
#endif
}

TEST_F(TraceApi, StreamingAMillionSampleTraceKeepsTheServersMemoryBounded) {
  // 999,999 control periods plus t = 0: kMaxSamples. One RK4 step a period keeps it quick.
  const std::string id = submit(
      port(), R"({"name": "1e6 samples", "simulation": {"duration": 999.999, "substeps": 1}})");
  const json job =
      wait_for(port(), id, {"succeeded", "failed", "canceled"}, std::chrono::seconds(300));
  ASSERT_EQ(job["status"], "succeeded") << job.dump();
  ASSERT_EQ(job["samples"], kMillion);

  // Each phase on a fresh server on the same database: the simulation's heap (and an earlier
  // phase's) is gone, what grows from the idle server's VmRSS is the serving.
  const auto fresh_server = [&] {
    start({}, measurable_env());
    EXPECT_EQ(get_job(port(), id)["status"], "succeeded");
    const pid_t pid = server_->pid();
    EXPECT_TRUE(reset_peak(pid)) << "cannot write /proc/" << pid << "/clear_refs";
    const long idle = status_kib(pid, "VmRSS");
    EXPECT_GT(idle, 0);
    return idle;
  };

  // Every download below is a whole 1e6-sample trace. A JSON answer decodes the trace once per
  // channel (so that no channel is held whole); in the Debug sanitizer build one decode takes
  // 15-25 s of a core, so a 17-channel JSON (17 decodes, over 5 minutes) is left out: memory
  // does not depend on it, a JSON pass holds one block whatever the number of channels, and
  // the 17-channel CSV has the largest pieces.

  // (a) One download, two channels (two passes).
  std::vector<Download> one{{"?channels=t,q1", false, 2}};
  const long baseline = fresh_server();
  RecordProperty("baseline_kib", std::to_string(baseline));
  const Phase a = download_all(*server_, id, one, baseline);
  expect_whole(one[0]);
  report("one", a, 1);
  // Measured, not asserted: the issue asks for the first byte within 50 ms; timing is not a
  // test requirement here (shared cores, sanitizers).
  std::cout << "[ latency  ] first body byte after " << one[0].ms_first_byte << " ms, whole body ("
            << mib(static_cast<long>(one[0].bytes / 1024)) << ") after " << one[0].ms_total << " ms"
            << std::endl;
  RecordProperty("first_byte_ms", std::to_string(one[0].ms_first_byte));
  EXPECT_LT(a.growth(), 32 * kMiB) << "one download grew the RSS by " << mib(a.growth());

  // (b) The issue's four at once: all channels (CSV), CSV and JSON subsets.
  std::vector<Download> four{{"?format=csv", true, 17},
                             {"?channels=tau1", false, 1},
                             {"?format=csv&channels=t,tau1,tau2", true, 3},
                             {"?channels=s2", false, 1}};
  const Phase b = download_all(*server_, id, four, fresh_server());
  for (const Download& d : four) expect_whole(d);
  report("four", b, four.size());
  // 36 MiB: a decoded block is 8,192 Samples of 23 doubles (1.5 MB) since traces can carry the
  // command and measurement channels, against 17 (1.1 MB) before, and each download holds a few;
  // measured 30-33 MiB here under ASan, whose quarantine keeps freed blocks a while. A trace
  // held whole would be 136 MB.
  EXPECT_LT(b.growth(), 36 * kMiB) << "four downloads grew the RSS by " << mib(b.growth());

  // (c) Sixteen at once: CSV with all channels and with subsets, JSON of one channel each.
  std::vector<Download> sixteen;
  const std::vector<std::string> csv_subsets = {"",      "t,q1", "q2,dq1,dq2", "tau1,tau2",
                                                "s1,s2", "x,y",  "xd,yd,t",    "qd1,qd2,dqd1,dqd2"};
  for (const std::string& c : csv_subsets) {
    sixteen.emplace_back(c.empty() ? "?format=csv" : "?format=csv&channels=" + c, true,
                         c.empty() ? 17 : split(c, ',').size());
  }
  for (const std::string c : {"t", "q1", "dq2", "tau1", "tau2", "s1", "y", "xd"}) {
    sixteen.emplace_back("?channels=" + c, false, 1);
  }
  ASSERT_EQ(sixteen.size(), 16u);
  const Phase c = download_all(*server_, id, sixteen, fresh_server());
  for (const Download& d : sixteen) expect_whole(d);
  report("sixteen", c, sixteen.size());
  EXPECT_LT(c.growth(), 64 * kMiB) << "sixteen downloads grew the RSS by " << mib(c.growth());

  // (d) The same trace evicted (--trace-retention 1 evicts it at open): a download simulates
  // the job again, a block at a time, and computes the desired states as it runs rather than
  // caching the run's 64 MB path (measured in Release: +64 MiB for one download before, +3
  // after).
  start({"--trace-retention", "1"}, measurable_env());
  const pid_t pid = server_->pid();
  ASSERT_TRUE(reset_peak(pid));
  const long idle = status_kib(pid, "VmRSS");
  std::vector<Download> again{{"?format=csv&channels=t,tau1", true, 2}};
  const Phase d = download_all(*server_, id, again, idle);
  expect_whole(again[0]);
  report("resimulated", d, 1);
  const std::string metrics = get("/metrics").body;
  EXPECT_NE(metrics.find("smcsim_traces_resimulated_total{result=\"identical\"} 1"),
            std::string::npos)
      << "the download was not simulated again, or differs";
  EXPECT_LT(d.growth(), 32 * kMiB) << "a re-simulated download grew the RSS by " << mib(d.growth());
}

}  // namespace
}  // namespace smcsim::testing
