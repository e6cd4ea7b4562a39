// GET .../trace of a run: JSON (channel by channel) or CSV (sample by sample), a window and a
// decimation of it, whole and cached when small, streamed when large.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <memory>

#include "api/api_common.hpp"
#include "api/problem.hpp"
#include "api/trace_source.hpp"
#include "jobs/job_spec.hpp"
#include "jobs/units.hpp"

namespace smcsim::server {
namespace {

// Above this many values (samples x channels) a trace is streamed rather than built whole and
// kept in the response cache: the paper job's 85,017 values (1.6 MB of JSON) are well under it,
// a 1e6-sample trace is far over it.
constexpr std::int64_t kWholeValues = 262'144;
// Rows a CSV chunk holds: about 350 kB with 17 channels.
constexpr std::size_t kCsvChunkRows = 1024;
constexpr std::int64_t kMaxEvery = 1'000'000;

struct TraceQuery {
  std::vector<std::size_t> channels;  // indices into kChannelNames, in the order asked
  double t0 = -INFINITY;
  double t1 = INFINITY;
  std::int64_t every = 1;
};

// The channels of `run`'s trace: its spec says whether it has an actuator or sensor section.
std::size_t channel_count_of(const JobRecord& run) {
  try {
    return parse_job_spec(nlohmann::json::parse(run.spec)).scenario.channel_count();
  } catch (const std::exception&) {
    return kIdealChannelCount;  // a spec that no longer parses has no trace to answer with
  }
}

TraceQuery parse_query(const Request& request, std::size_t channel_count) {
  TraceQuery q;
  if (const std::optional<std::string> list = request.query_param("channels")) {
    for (const std::string& name : split_list(*list)) {
      const auto at = std::find(kChannelNames.begin(), kChannelNames.end(), name);
      if (at == kChannelNames.end()) {
        std::string known;
        for (const std::string_view n : kChannelNames)
          known += (known.empty() ? "" : ",") + std::string(n);
        throw ApiError(400, "", "unknown channel '" + name + "'; channels are " + known,
                       {{"/channels", "unknown channel '" + name + "'"}});
      }
      const auto c = static_cast<std::size_t>(at - kChannelNames.begin());
      if (c >= channel_count) {
        throw ApiError(400, "",
                       "channel '" + name +
                           "' is recorded only for runs with an actuator or sensor section; "
                           "this run's actuator and sensor are ideal (tau is the command, q and "
                           "dq what the controller read)",
                       {{"/channels", "'" + name + "' is not in this run's trace"}});
      }
      if (std::find(q.channels.begin(), q.channels.end(), c) == q.channels.end()) {
        q.channels.push_back(c);
      }
    }
  } else {
    for (std::size_t c = 0; c < channel_count; ++c) q.channels.push_back(c);
  }
  const plots::TimeWindow window = time_window(request);
  q.t0 = window.t0.value_or(q.t0);
  q.t1 = window.t1.value_or(q.t1);
  if (const std::optional<std::string> text = request.query_param("every")) {
    std::int64_t v = 0;
    const auto [end, ec] = std::from_chars(text->data(), text->data() + text->size(), v);
    if (ec != std::errc() || end != text->data() + text->size() || v < 1 || v > kMaxEvery) {
      throw ApiError(
          400, "",
          "every must be an integer in [1, " + std::to_string(kMaxEvery) + "], got '" + *text + "'",
          {{"/every", "out of range"}});
    }
    q.every = v;
  }
  return q;
}

// Which samples the query keeps: those with t0 <= t <= t1, the first of them and every
// `every`-th after it.
class Selection {
 public:
  explicit Selection(const TraceQuery& q) : q_(q) {}
  bool keep(const Sample& s) {
    const double t = s[static_cast<std::size_t>(Channel::kT)];
    if (t < q_.t0 || t > q_.t1) return false;
    return in_window_++ % q_.every == 0;
  }

 private:
  const TraceQuery& q_;
  std::int64_t in_window_ = 0;
};

// Each column named with its unit, "t_s,q1_rad,tau1_N_m" (jobs/units.hpp): a CSV has no other
// place to say it.
std::string csv_header(const TraceQuery& q) {
  std::string out;
  for (std::size_t i = 0; i < q.channels.size(); ++i) {
    out += (i ? "," : "") + units::csv_column(q.channels[i]);
  }
  return out + "\n";
}

void csv_row(std::string& out, const TraceQuery& q, const Sample& s) {
  for (std::size_t i = 0; i < q.channels.size(); ++i) {
    if (i) out += ',';
    out += format_double(s[q.channels[i]]);
  }
  out += '\n';
}

std::string json_prefix(const std::string& id, bool complete, const TraceQuery& q) {
  std::string out =
      "{\"job\":\"" + id + "\",\"complete\":" + (complete ? "true" : "false") + ",\"units\":{";
  for (std::size_t i = 0; i < q.channels.size(); ++i) {
    const units::Unit& u = units::kChannels[q.channels[i]];
    out += (i ? ",\"" : "\"") + std::string(u.name) + "\":\"" + std::string(u.unit) + "\"";
  }
  return out + "},\"channels\":{";
}

// The whole body at once, from one pass over the source.
std::string whole_body(SampleSource& source, const TraceQuery& q, const std::string& format,
                       const std::string& id) {
  std::vector<std::vector<double>> columns(q.channels.size());
  std::string csv = format == "csv" ? csv_header(q) : "";
  Selection select(q);
  std::vector<Sample> block;
  std::size_t kept = 0;
  while (source.next(block)) {
    for (const Sample& s : block) {
      if (!select.keep(s)) continue;
      ++kept;
      if (format == "csv") {
        csv_row(csv, q, s);
      } else {
        for (std::size_t i = 0; i < q.channels.size(); ++i) columns[i].push_back(s[q.channels[i]]);
      }
    }
  }
  if (format == "csv") return csv;
  std::string out = json_prefix(id, source.complete(), q);
  out.reserve(kept * q.channels.size() * 20 + 256);
  for (std::size_t i = 0; i < q.channels.size(); ++i) {
    out += (i ? ",\"" : "\"") + std::string(kChannelNames[q.channels[i]]) + "\":[";
    for (std::size_t k = 0; k < columns[i].size(); ++k) {
      if (k) out += ',';
      out += format_double(columns[i][k]);
    }
    out += ']';
  }
  return out + "},\"samples\":" + std::to_string(kept) + "}";
}

// The body piece by piece. CSV takes one pass over the source. JSON takes one pass per
// channel, since a channel's values all come before the next channel's; to spare passes (each
// decodes or simulates the trace again) a pass also holds as many of the following channels as
// fit in kWholeValues, and writes them out after its own. A 1e6-sample trace still takes one
// pass per channel; 20,001 samples of 17 channels take two.
class StreamedBody {
 public:
  StreamedBody(TraceSourceFactory open, TraceQuery q, std::string format, std::string id)
      : open_(std::move(open)), q_(std::move(q)), format_(std::move(format)), id_(std::move(id)) {}

  bool operator()(std::string& out) {
    if (draining_) return drain(out);
    if (!source_) return start_pass(out);
    if (at_ == block_.size()) {
      at_ = 0;
      if (!source_->next(block_)) return finish_pass(out);
    }
    if (format_ == "csv") {
      const std::size_t end = std::min(block_.size(), at_ + kCsvChunkRows);
      for (; at_ < end; ++at_) {
        if (select_->keep(block_[at_])) csv_row(out, q_, block_[at_]);
      }
      return true;
    }
    const std::size_t c = q_.channels[channel_];
    for (; at_ < block_.size(); ++at_) {
      const Sample& s = block_[at_];
      if (!select_->keep(s)) continue;
      if (!first_value_) out += ',';
      first_value_ = false;
      out += format_double(s[c]);
      for (std::size_t j = 0; j < held_.size(); ++j)
        held_[j].push_back(s[q_.channels[channel_ + 1 + j]]);
      if (first_pass_) ++kept_;
    }
    return true;
  }

 private:
  bool start_pass(std::string& out) {
    source_ = open_();
    if (!source_) throw StoreError("the trace was deleted while it was read");
    select_.emplace(q_);
    if (format_ == "csv") {
      out += csv_header(q_);
      return true;
    }
    if (channel_ == 0) out += json_prefix(id_, source_->complete(), q_);
    out +=
        (channel_ == 0 ? "\"" : ",\"") + std::string(kChannelNames[q_.channels[channel_]]) + "\":[";
    first_value_ = true;
    // The first pass knows only the source's length, an upper bound of what the query keeps;
    // later passes know the count itself.
    const std::int64_t per_channel =
        std::max<std::int64_t>(1, first_pass_ ? source_->samples() : kept_);
    const auto fit = static_cast<std::size_t>(kWholeValues / per_channel);
    held_.assign(std::min(fit, q_.channels.size() - channel_ - 1), {});
    return true;
  }

  bool finish_pass(std::string& out) {
    source_.reset();
    if (format_ == "csv") return false;
    out += ']';
    first_pass_ = false;
    draining_ = !held_.empty();
    drained_ = 0;
    drain_at_ = 0;
    return draining_ || next_channel(out, 1);
  }

  // Writes the held channels, one block's worth of values per call.
  bool drain(std::string& out) {
    const std::vector<double>& values = held_[drained_];
    if (drain_at_ == 0) {
      out += ",\"" + std::string(kChannelNames[q_.channels[channel_ + 1 + drained_]]) + "\":[";
    }
    const std::size_t end =
        std::min(values.size(), drain_at_ + static_cast<std::size_t>(kTraceBlockSamples));
    for (; drain_at_ < end; ++drain_at_) {
      if (drain_at_) out += ',';
      out += format_double(values[drain_at_]);
    }
    if (drain_at_ < values.size()) return true;
    out += ']';
    drain_at_ = 0;
    if (++drained_ < held_.size()) return true;
    draining_ = false;
    const std::size_t done = 1 + held_.size();
    held_.clear();
    return next_channel(out, done);
  }

  bool next_channel(std::string& out, std::size_t done) {
    channel_ += done;
    if (channel_ < q_.channels.size()) return true;
    out += "},\"samples\":" + std::to_string(kept_) + "}";
    return false;
  }

  TraceSourceFactory open_;
  TraceQuery q_;
  std::string format_;
  std::string id_;
  std::unique_ptr<SampleSource> source_;
  std::optional<Selection> select_;
  std::vector<Sample> block_;
  std::size_t at_ = 0;
  std::size_t channel_ = 0;  // the channel this pass writes as it reads
  bool first_value_ = true;
  bool first_pass_ = true;
  std::int64_t kept_ = 0;
  std::vector<std::vector<double>> held_;  // the channels after channel_ this pass holds
  bool draining_ = false;
  std::size_t drained_ = 0;
  std::size_t drain_at_ = 0;
};

}  // namespace

Response trace_answer(Services& s, const Request& request, const JobRecord& run,
                      const TraceSourceFactory& open) {
  const std::string& id = run.id;
  const std::string format = csv_or_json(request);
  const TraceQuery query = parse_query(request, channel_count_of(run));
  const std::string etag = etag_for({&run}, request);
  const auto headers = [&](Response& r, const SampleSource& from) {
    immutable(r, etag);
    r.set_header("X-Trace-Complete", from.complete() ? "true" : "false");
    from.provenance().apply(r);
    if (format == "csv") {
      r.content_type = "text/csv; charset=utf-8";
      r.set_header("Content-Disposition", "inline; filename=\"" + id + ".csv\"");
    }
  };
  if (if_none_match(request, etag)) return not_modified(request, etag);
  const auto channels = static_cast<std::int64_t>(query.channels.size());
  std::unique_ptr<SampleSource> source;
  const auto whole = [&] {
    return serve_immutable(s, request, etag, [&] {
      if (!source) source = open();
      if (!source) throw ApiError(404, "", id + " has no stored trace");
      Response r;
      headers(r, *source);
      r.body = whole_body(*source, query, format, id);
      return r;
    });
  };
  // A stored job's record knows its length: a small trace is answered from the cache without
  // reading the store.
  if (run.samples > 0 && run.samples * channels <= kWholeValues) return whole();
  source = open();
  if (!source) throw ApiError(404, "", id + " has no stored trace");
  if (source->samples() * channels <= kWholeValues) return whole();
  Response r;
  headers(r, *source);
  source.reset();  // each pass opens its own
  r.stream = [body = std::make_shared<StreamedBody>(open, query, format, id)](std::string& out) {
    return (*body)(out);
  };
  return r;
}

}  // namespace smcsim::server
