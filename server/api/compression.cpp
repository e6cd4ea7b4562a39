#include "api/compression.hpp"

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <memory>
#include <stdexcept>

#include "api/api_common.hpp"

namespace smcsim::server {
namespace {

// 15 window bits plus 16: a gzip wrapper rather than zlib's.
constexpr int kGzipWindowBits = 15 + 16;
constexpr int kCachedLevel = 6;
constexpr int kFastLevel = 1;

bool compressible(const std::string& content_type) {
  const std::string type = lower(content_type.substr(0, content_type.find(';')));
  return type.starts_with("text/") || type == "application/json" ||
         type == "application/problem+json" || type == "image/svg+xml" ||
         type == "text/event-stream";
}

// A deflate stream that outlives the handler, for a streamed body.
class Deflater {
 public:
  explicit Deflater(int level) {
    if (deflateInit2(&z_, level, Z_DEFLATED, kGzipWindowBits, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
      throw std::runtime_error("zlib: deflateInit2 failed");
    }
  }
  ~Deflater() { deflateEnd(&z_); }
  Deflater(const Deflater&) = delete;
  Deflater& operator=(const Deflater&) = delete;

  void run(std::string_view in, int flush, std::string& out) {
    z_.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
    z_.avail_in = static_cast<uInt>(in.size());
    char buffer[64 * 1024];
    do {
      z_.next_out = reinterpret_cast<Bytef*>(buffer);
      z_.avail_out = sizeof buffer;
      const int rc = deflate(&z_, flush);
      if (rc == Z_STREAM_ERROR) throw std::runtime_error("zlib: deflate failed");
      out.append(buffer, sizeof buffer - z_.avail_out);
    } while (z_.avail_out == 0 || (flush == Z_FINISH && z_.avail_in > 0));
  }

 private:
  z_stream z_{};
};

}  // namespace

bool accepts_gzip(std::string_view accept_encoding) {
  for (const std::string& part : split_list(std::string(accept_encoding))) {
    std::string coding = lower(part.substr(0, part.find(';')));
    coding.erase(std::remove_if(coding.begin(), coding.end(),
                                [](unsigned char c) { return std::isspace(c); }),
                 coding.end());
    if (coding != "gzip" && coding != "x-gzip" && coding != "*") continue;
    const std::size_t q = part.find("q=");
    if (q == std::string::npos) return true;
    try {
      if (std::stod(part.substr(q + 2)) > 0.0) return true;
    } catch (const std::exception&) {
      // a malformed q: as if the coding were not listed
    }
  }
  return false;
}

std::string gzip(std::string_view data, int level) {
  Deflater deflater(level);
  std::string out;
  out.reserve(data.size() / 4 + 64);
  deflater.run(data, Z_FINISH, out);
  return out;
}

std::string gzip_etag(const std::string& etag) {
  if (etag.size() >= 2 && etag.back() == '"') return etag.substr(0, etag.size() - 1) + "-gz\"";
  return etag + "-gz";
}

Response ResponseEncoder::encode(const std::optional<std::string>& accept_encoding,
                                 Response response) const {
  if (response.status != 200 || !compressible(response.content_type)) return response;
  response.set_header("Vary", "Accept-Encoding");
  if (!accept_encoding || !accepts_gzip(*accept_encoding)) return response;
  const std::optional<std::string> etag = response.header("ETag");
  const auto mark = [&](Response& r) {
    r.set_header("Content-Encoding", "gzip");
    if (etag) {
      for (auto& [name, value] : r.headers) {
        if (lower(name) == "etag") value = gzip_etag(*etag);
      }
    }
  };
  if (response.stream) {
    auto deflater = std::make_shared<Deflater>(kFastLevel);
    // An event is due at the client when it is sent, not when zlib's buffer fills.
    const int flush = lower(response.content_type).starts_with("text/event-stream")
                          ? Z_SYNC_FLUSH
                          : Z_NO_FLUSH;
    response.stream = [inner = std::move(response.stream), deflater, flush](std::string& out) {
      std::string piece;
      const bool more = inner(piece);
      deflater->run(piece, more ? flush : Z_FINISH, out);
      return more;
    };
    mark(response);
    return response;
  }
  if (response.body.size() < kMinBytes) return response;
  if (!etag) {
    response.body = gzip(response.body, kFastLevel);
    mark(response);
    return response;
  }
  const std::string key = gzip_etag(*etag);
  if (const std::shared_ptr<const Response> cached = cache_.get(key)) return *cached;
  response.body = gzip(response.body, kCachedLevel);
  mark(response);
  cache_.put(key, response);
  return response;
}

}  // namespace smcsim::server
