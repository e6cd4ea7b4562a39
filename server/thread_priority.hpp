#pragma once

#include <string>

namespace smcsim::server {

/// Nice value of the server's background threads (simulation workers, WAL checkpointer), above
/// the HTTP threads' 0: when both want a core, answers come first; when the server is otherwise
/// idle, background work loses nothing.
inline constexpr int kBackgroundNice = 10;

/// Moves the calling thread (Linux: the nice value is per thread) to kBackgroundNice. A refusal
/// is logged, naming `thread`, and the thread runs on at the process's priority.
void lower_to_background_priority(const std::string& thread);

}  // namespace smcsim::server
