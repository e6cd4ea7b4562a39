#pragma once
// The /v1/sweeps routes: plain functions of a Request over the services.

#include "api/jobs_api.hpp"

namespace smcsim::server {

/// Registers POST/GET /v1/sweeps, GET/DELETE /v1/sweeps/{id}, GET /v1/sweeps/{id}/points,
/// GET /v1/sweeps/{id}/points/{n}/trace and .../plots/{kind}, GET /v1/sweeps/{id}/plots/{metric}.
void add_sweep_routes(Router& router, Services& services);

}  // namespace smcsim::server
