#include "api/response_cache.hpp"

namespace smcsim::server {

std::shared_ptr<const Response> ResponseCache::get(const std::string& etag) {
  std::lock_guard lock(mutex_);
  const auto it = index_.find(etag);
  if (it == index_.end()) return nullptr;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->response;
}

void ResponseCache::put(const std::string& etag, Response response) {
  const std::size_t size = response.body.size();
  if (size > max_bytes_ / 4) return;
  auto shared = std::make_shared<const Response>(std::move(response));
  std::lock_guard lock(mutex_);
  if (index_.count(etag)) return;  // another thread rendered it too
  lru_.push_front({etag, std::move(shared)});
  index_[etag] = lru_.begin();
  bytes_ += size;
  while (bytes_ > max_bytes_ && !lru_.empty()) {
    bytes_ -= lru_.back().response->body.size();
    index_.erase(lru_.back().etag);
    lru_.pop_back();
  }
}

std::size_t ResponseCache::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}

}  // namespace smcsim::server
