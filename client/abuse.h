#pragma once
// hardline-client abuse: the attacks of issue #25 in a loop against a running server, for the
// soak test (README "Reliability"). Each round comes from another loopback address when the
// server is on loopback, as many clients would, so a lockout one round earns does not stop
// the next, nor the load sessions beside it.
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "net.h"

namespace hardline::client {

struct AbuseOptions {
  Url url;
  std::optional<std::string> token;  // the server's: attacks a token holder could make use it
  double duration_s = 60.0;
};

// Runs whole rounds until the duration is over (at least one); the report counts each attack's answers by kind and lists
// `unexpected` ones (a 5xx, a refused connection, an answer the attack should not get).
nlohmann::json run_abuse(const AbuseOptions& options);

}  // namespace hardline::client
