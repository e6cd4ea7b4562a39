#include "store/store.hpp"

#include "store/sqlite_store.hpp"

namespace smcsim::server {

std::unique_ptr<Store> open_store(const std::string& db, const StoreOptions& options) {
  // Config has refused a URL (scheme://) already: what reaches here is a file path.
  return std::make_unique<SqliteStore>(db, options.max_bytes, options.trace_retention_bytes);
}

}  // namespace smcsim::server
