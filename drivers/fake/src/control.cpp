#include "tau/fake/control.hpp"

#include <charconv>
#include <cstdio>
#include <stdexcept>
#include <vector>

namespace tau::fake {

namespace {

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() &&
           (line[i] == ' ' || line[i] == '\t' || line[i] == '\n' || line[i] == '\r')) {
      ++i;
    }
    const std::size_t start = i;
    while (i < line.size() &&
           !(line[i] == ' ' || line[i] == '\t' || line[i] == '\n' || line[i] == '\r')) {
      ++i;
    }
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

[[noreturn]] void fail(const std::string& message) {
  throw std::invalid_argument(message);
}

std::uint64_t parse_number(std::string_view word, const char* what, std::uint64_t max) {
  int base = 10;
  if (word.size() > 2 && word[0] == '0' && (word[1] == 'x' || word[1] == 'X')) {
    base = 16;
    word.remove_prefix(2);
  }
  std::uint64_t value = 0;
  const auto [ptr, ec] = std::from_chars(word.data(), word.data() + word.size(), value, base);
  if (ec != std::errc{} || ptr != word.data() + word.size() || value > max) {
    fail(std::string("bad ") + what + " '" + std::string(word) + "': expected 0.." +
         std::to_string(max));
  }
  return value;
}

std::uint8_t parse_node(std::string_view word) {
  if (word == "all") return 0;
  const std::uint64_t n = parse_number(word, "node", 127);
  if (n == 0) fail("bad node '0': expected a node-ID 1..127 or 'all'");
  return static_cast<std::uint8_t>(n);
}

}  // namespace

std::vector<StoredError> parse_stored_errors(std::string_view text) {
  std::uint8_t node = 0;
  if (const std::size_t colon = text.find(':'); colon != std::string_view::npos) {
    node = parse_node(text.substr(0, colon));
    text.remove_prefix(colon + 1);
  }
  std::vector<StoredError> out;
  while (true) {
    const std::size_t comma = text.find(',');
    const std::string_view word = text.substr(0, comma);
    const auto code = static_cast<std::uint16_t>(parse_number(word, "EMCY code", 0xFFFF));
    if (code == 0) fail("bad EMCY code '" + std::string(word) + "': 0x0000 means no error");
    out.push_back(StoredError{node, code});
    if (comma == std::string_view::npos) break;
    text.remove_prefix(comma + 1);
  }
  return out;
}

std::string_view control_help() noexcept {
  return "fault NODE [CODE] [latched]  fault with EMCY CODE (default 0x1000); latched: reset "
         "refused until clear\n"
         "no-heartbeat NODE            stop producing heartbeats\n"
         "silence NODE                 stop answering SYNC/PDOs (no TPDOs, RPDOs dropped)\n"
         "ignore-target NODE           hold position, statusword bit 12 = 0\n"
         "delay NODE MS                delay every frame the drive sends by MS ms\n"
         "malformed NODE               send malformed frames (short TPDOs, 2-byte heartbeats, "
         "29-bit/RTR frames)\n"
         "dropout NODE [MS]            drop off the bus for MS ms (0 or omitted: until clear), "
         "then boot up again\n"
         "sto NODE on|off              safe torque off: power stage off, statusword bit 4 low "
         "and bit 15 high, enabling refused; off: enable again\n"
         "clear NODE                   clear every injection (and release STO)\n"
         "status [NODE]                one line per drive\n"
         "help                         this list\n"
         "NODE is a node-ID 1..127 or 'all'\n";
}

ControlCommand parse_control_command(std::string_view line) {
  const std::vector<std::string_view> w = split(line);
  if (w.empty()) fail("empty command: try 'help'");
  ControlCommand c;
  const std::string_view verb = w[0];
  auto want = [&](std::size_t min_words, std::size_t max_words, const char* usage) {
    if (w.size() < min_words || w.size() > max_words) fail(std::string("usage: ") + usage);
  };
  if (verb == "help") {
    want(1, 1, "help");
    c.kind = ControlCommand::Kind::kHelp;
    return c;
  }
  if (verb == "status") {
    want(1, 2, "status [NODE]");
    c.kind = ControlCommand::Kind::kStatus;
    c.node = w.size() == 2 ? parse_node(w[1]) : 0;
    return c;
  }
  c.kind = ControlCommand::Kind::kInject;
  if (verb == "fault") {
    want(2, 4, "fault NODE [CODE] [latched]");
    InjectFault f{0x1000, false};
    for (std::size_t i = 2; i < w.size(); ++i) {
      if (w[i] == "latched") {
        f.latched = true;
      } else if (i == 2) {
        f.emcy_code = static_cast<std::uint16_t>(parse_number(w[i], "EMCY code", 0xFFFF));
      } else {
        fail("bad word '" + std::string(w[i]) + "': usage: fault NODE [CODE] [latched]");
      }
    }
    c.injection = f;
  } else if (verb == "no-heartbeat") {
    want(2, 2, "no-heartbeat NODE");
    c.injection = StopHeartbeat{};
  } else if (verb == "silence") {
    want(2, 2, "silence NODE");
    c.injection = Silence{};
  } else if (verb == "ignore-target") {
    want(2, 2, "ignore-target NODE");
    c.injection = IgnoreTarget{};
  } else if (verb == "delay") {
    want(3, 3, "delay NODE MS");
    c.injection =
        DelayResponses{static_cast<std::uint32_t>(parse_number(w[2], "delay (ms)", 60'000))};
  } else if (verb == "malformed") {
    want(2, 2, "malformed NODE");
    c.injection = SendMalformed{};
  } else if (verb == "dropout") {
    want(2, 3, "dropout NODE [MS]");
    c.injection = DropOut{
        w.size() == 3 ? static_cast<std::uint32_t>(parse_number(w[2], "off time (ms)", 3'600'000))
                      : 0U};
  } else if (verb == "sto") {
    want(3, 3, "sto NODE on|off");
    if (w[2] != "on" && w[2] != "off") {
      fail("bad word '" + std::string(w[2]) + "': usage: sto NODE on|off");
    }
    c.injection = SafeTorqueOff{w[2] == "on"};
  } else if (verb == "clear") {
    want(2, 2, "clear NODE");
    c.injection = ClearInjections{};
  } else {
    fail("unknown command '" + std::string(verb) + "': try 'help'");
  }
  c.node = parse_node(w[1]);
  return c;
}

std::string describe(const Injection& injection) {
  char buf[64];
  if (const auto* f = std::get_if<InjectFault>(&injection)) {
    std::snprintf(buf, sizeof buf, "fault 0x%04X%s", f->emcy_code, f->latched ? " latched" : "");
    return buf;
  }
  if (std::holds_alternative<StopHeartbeat>(injection)) return "no-heartbeat";
  if (std::holds_alternative<Silence>(injection)) return "silence";
  if (std::holds_alternative<IgnoreTarget>(injection)) return "ignore-target";
  if (const auto* d = std::get_if<DelayResponses>(&injection)) {
    return "delay " + std::to_string(d->delay_ms) + " ms";
  }
  if (std::holds_alternative<SendMalformed>(injection)) return "malformed";
  if (const auto* s = std::get_if<SafeTorqueOff>(&injection)) {
    return s->active ? "sto on" : "sto off";
  }
  if (const auto* o = std::get_if<DropOut>(&injection)) {
    return o->off_ms == 0 ? std::string("dropout until clear")
                          : "dropout " + std::to_string(o->off_ms) + " ms";
  }
  return "clear";
}

}  // namespace tau::fake
