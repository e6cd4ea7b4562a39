#pragma once
// schemas/*.json, embedded at build time so the server serves exactly what the repository holds.

#include <optional>
#include <string>
#include <string_view>

namespace smcsim::server {

/// The names GET /v1/schemas/{name} knows, for error messages.
inline constexpr std::string_view kSchemaNames = "job, sweep, bounds_request, problem";

/// schemas/{name}.schema.json, or nullopt for an unknown name.
std::optional<std::string_view> schema_document(const std::string& name);

/// schemas/openapi.json.
extern const std::string_view kOpenApiDocument;

}  // namespace smcsim::server
