// A stored trace's header and first block as a damaged database could hand them back: decoding
// gives samples or throws TraceCorrupt, and never crashes, hangs or allocates without bound.
// Input: the 36-byte header (TraceHeader::serialize), then the bytes of block 0. A header that
// needs a scenario gets the paper scenario.
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "smcsim/simulator.hpp"
#include "store/trace_codec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smcsim::server;
  static const smcsim::Scenario scenario;
  constexpr std::size_t kHeader = 36;
  if (size < kHeader) return 0;
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  try {
    const TraceHeader header = TraceHeader::parse(in.substr(0, kHeader));
    TraceDecoder decoder(header, &scenario);
    std::vector<smcsim::Sample> samples;
    if (!decoder.done()) decoder.next_block(in.substr(kHeader), samples);
  } catch (const TraceCorrupt&) {
    // the expected answer to damaged bytes
  }
  return 0;
}
