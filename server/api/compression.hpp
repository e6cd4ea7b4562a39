#pragma once
// Content-Encoding for every response, in one place: gzip when the client accepts it, with the
// compressed bodies of immutable results kept in the response cache, so that a popular trace
// is compressed once, not per request. The transport itself never compresses
// (http/http_server.cpp hides Accept-Encoding from httplib).

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "api/http_types.hpp"
#include "api/response_cache.hpp"

namespace smcsim::server {

/// True when an Accept-Encoding value accepts gzip (listed, or "*", with q > 0).
bool accepts_gzip(std::string_view accept_encoding);

/// RFC 1952 gzip of `data` at zlib `level` (1 fast .. 9 small).
std::string gzip(std::string_view data, int level);

/// The ETag of the gzip form of a response whose identity form has `etag`: a strong validator
/// must differ between encodings ("abc" -> "abc-gz").
std::string gzip_etag(const std::string& etag);

class ResponseEncoder {
 public:
  /// Bodies shorter than this are sent as they are: gzip would save less than its overhead
  /// and the client's time to inflate.
  static constexpr std::size_t kMinBytes = 1024;

  explicit ResponseEncoder(ResponseCache& cache) : cache_(cache) {}

  /// Adds Vary: Accept-Encoding to compressible 200 answers (JSON, CSV, SVG, HTML, text) and,
  /// when `accept_encoding` accepts gzip, compresses them: a streamed body as it streams, an
  /// immutable one (it has an ETag) once at level 6 and then from the cache, any other at
  /// level 1.
  [[nodiscard]] Response encode(const std::optional<std::string>& accept_encoding,
                                Response response) const;

 private:
  ResponseCache& cache_;
};

}  // namespace smcsim::server
