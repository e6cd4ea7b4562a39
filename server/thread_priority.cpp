#include "thread_priority.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include "log.hpp"

namespace smcsim::server {

void lower_to_background_priority(const std::string& thread) {
  if (setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), kBackgroundNice) != 0) {
    log_line("could not lower the priority of the " + thread +
             " thread; it runs at the process's");
  }
}

}  // namespace smcsim::server
