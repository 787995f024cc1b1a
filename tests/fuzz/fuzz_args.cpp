// libFuzzer target of phev_study's argument parser (examples/phev_study/args.hpp): the input is
// the argument list, one argument per line. The parser may reject arguments only with
// dpems::InvalidInput; a crash, a sanitizer report, another exception, an exit or output is a
// bug. Built with the other fuzz targets (-DDPEMS_FUZZ=ON), run by tests/fuzz/run.sh.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <phev_study/args.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> args;
  std::size_t pos = 0;
  while (pos <= text.size() && args.size() < 64) {
    const std::size_t nl = text.find('\n', pos);
    args.push_back(text.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos));
    if (nl == std::string::npos) break;
    pos = nl + 1;
  }
  try {
    const phev::Args a = phev::parse_args(args);
    // what the parser accepted is in range
    if (!a.help) {
      a.st.validate();
      if (a.cycle.empty() || a.out.empty() || a.data_dir.empty()) __builtin_trap();
      if (a.st.options.threads > 1024) __builtin_trap();
    }
  } catch (const dpems::InvalidInput&) {
    // a clear rejection is the expected outcome for malformed arguments
  }
  return 0;
}
