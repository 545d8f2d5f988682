#include "tau/cli/args.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

namespace tau::cli {

namespace {

std::string quoted(std::string_view text) {
  return "'" + std::string(text) + "'";
}

std::string num_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

bool looks_like_number(std::string_view arg) {
  return arg.size() >= 2 && arg[0] == '-' &&
         (std::isdigit(static_cast<unsigned char>(arg[1])) != 0 || arg[1] == '.');
}

std::vector<std::string> split_names(std::string_view names) {
  std::vector<std::string> out;
  std::size_t pos = 0;
  while (pos < names.size()) {
    std::size_t end = names.find(',', pos);
    if (end == std::string_view::npos) end = names.size();
    std::string_view n = names.substr(pos, end - pos);
    while (!n.empty() && n.front() == ' ') n.remove_prefix(1);
    while (!n.empty() && n.back() == ' ') n.remove_suffix(1);
    if (!n.empty()) out.emplace_back(n);
    pos = end + 1;
  }
  if (out.empty()) throw std::invalid_argument("tau::cli: an option needs a name");
  for (const std::string& n : out) {
    if (n.size() < 2 || n[0] != '-' || (n.size() > 2 && n[1] != '-')) {
      throw std::invalid_argument("tau::cli: bad option name '" + n + "' (-x or --name)");
    }
  }
  return out;
}

}  // namespace

int usage_error(std::string_view prog, const UsageError& error, std::ostream* err) {
  std::ostream& out = err != nullptr ? *err : std::cerr;
  out << prog << ": " << error.what() << " (see --help)\n";
  return kUsageExit;
}

long long parse_integer(std::string_view what, std::string_view text, long long min,
                        long long max) {
  long long v = 0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  if (!text.empty() && *first == '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, v);
  if (text.empty() || ec != std::errc{} || ptr != last || v < min || v > max) {
    throw UsageError(std::string(what) + ": " + quoted(text) + " is not an integer in " +
                     std::to_string(min) + ".." + std::to_string(max));
  }
  return v;
}

double parse_number(std::string_view what, std::string_view text, double min, double max) {
  double v = 0.0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  if (!text.empty() && *first == '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, v);
  const std::string head = std::string(what) + ": " + quoted(text);
  if (ec == std::errc::result_out_of_range && ptr == last) {
    throw UsageError(head + " is out of range");
  }
  if (text.empty() || ec != std::errc{} || ptr != last) throw UsageError(head + " is not a number");
  if (!std::isfinite(v)) throw UsageError(head + " must be a finite number");
  if (v < min || v > max) {
    std::string range;
    if (std::isinf(min)) {
      range = "<= " + num_text(max);
    } else if (std::isinf(max)) {
      range = ">= " + num_text(min);
    } else {
      range = "in " + num_text(min) + ".." + num_text(max);
    }
    throw UsageError(head + " is not a number " + range);
  }
  return v;
}

std::vector<std::string_view> split_list(std::string_view what, std::string_view text) {
  std::vector<std::string_view> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = std::min(text.find(',', pos), text.size());
    const std::string_view item = text.substr(pos, comma - pos);
    if (item.empty()) {
      throw UsageError(std::string(what) + ": empty entry in " + quoted(text) +
                       " (expected a comma list, e.g. 1,2,3)");
    }
    out.push_back(item);
    pos = comma + 1;
  }
  return out;
}

std::vector<long long> parse_integer_list(std::string_view what, std::string_view text,
                                          long long min, long long max, bool ranges) {
  std::vector<long long> out;
  for (const std::string_view item : split_list(what, text)) {
    const std::size_t dash = ranges ? item.find('-', 1) : std::string_view::npos;
    if (dash == std::string_view::npos) {
      out.push_back(parse_integer(what, item, min, max));
      continue;
    }
    const long long a = parse_integer(what, item.substr(0, dash), min, max);
    const long long b = parse_integer(what, item.substr(dash + 1), min, max);
    if (b < a) throw UsageError(std::string(what) + ": range " + quoted(item) + " is backwards");
    for (long long n = a; n <= b; ++n) out.push_back(n);
  }
  return out;
}

Parser::Parser(std::string prog, std::string usage, std::string description)
    : prog_(std::move(prog)), usage_(std::move(usage)), description_(std::move(description)) {}

Parser& Parser::command(std::string name, std::string args, int arity, std::string help) {
  commands_.push_back({std::move(name), std::move(args), arity, std::move(help)});
  return *this;
}

std::string Parser::primary(std::string_view names) {
  const std::vector<std::string> all = split_names(names);
  for (const std::string& n : all) {
    if (n.starts_with("--")) return n;
  }
  return all.front();
}

Option& Parser::add(std::string_view names, std::string value_name, std::string help,
                    std::function<void(std::string_view)> apply) {
  Option o;
  o.names_ = split_names(names);
  for (const std::string& n : o.names_) {
    if (n == "-h" || n == "--help" || find(n) != nullptr) {
      throw std::invalid_argument("tau::cli: option " + n + " declared twice");
    }
  }
  o.value_name_ = std::move(value_name);
  o.help_ = std::move(help);
  o.apply_ = std::move(apply);
  options_.push_back(std::move(o));
  return options_.back();
}

Option& Parser::flag(std::string_view names, bool& out, std::string help) {
  return add(names, {}, std::move(help), [&out](std::string_view) { out = true; });
}

Option& Parser::flag(std::string_view names, std::function<void()> apply, std::string help) {
  return add(names, {}, std::move(help), [apply = std::move(apply)](std::string_view) { apply(); });
}

Option& Parser::option(std::string_view names, std::string value_name,
                       std::function<void(std::string_view)> apply, std::string help) {
  if (value_name.empty()) throw std::invalid_argument("tau::cli: an option's value needs a name");
  return add(names, std::move(value_name), std::move(help), std::move(apply));
}

Option* Parser::find(std::string_view name) {
  for (Option& o : options_) {
    if (std::find(o.names_.begin(), o.names_.end(), name) != o.names_.end()) return &o;
  }
  return nullptr;
}

const Parser::Command* Parser::find_command(std::string_view name) const {
  for (const Command& c : commands_) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

std::string Parser::command_list() const {
  std::string out;
  for (const Command& c : commands_) out += (out.empty() ? "" : ", ") + c.name;
  return out;
}

Parsed Parser::parse(int argc, const char* const* argv) {
  std::vector<std::string> args;
  for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
  return parse(args);
}

Parsed Parser::parse(const std::vector<std::string>& args) {
  Parsed out;
  given_.clear();
  // -h/--help anywhere before "--" wins over every other problem.
  for (const std::string& arg : args) {
    if (arg == "--") break;
    if (arg == "-h" || arg == "--help") out.help = true;
  }
  std::vector<Given> values;
  std::vector<std::string> words;
  scan(args, out.help, values, words);
  take_command(words, out);
  if (out.help) return out;
  out.positional = std::move(words);
  check_given(values, out.command);
  check_arity(out);
  for (const Given& g : values) g.option->apply_(g.value);
  return out;
}

void Parser::scan(const std::vector<std::string>& args, bool help, std::vector<Given>& values,
                  std::vector<std::string>& words) {
  bool options_done = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (!options_done && arg == "--") {
      options_done = true;
      continue;
    }
    if (options_done || !arg.starts_with("-") || arg == "-" || looks_like_number(arg)) {
      words.push_back(arg);
      continue;
    }
    if (arg == "-h" || arg == "--help") continue;
    std::string name = arg;
    std::optional<std::string> value;
    if (const std::size_t eq = arg.find('='); arg.starts_with("--") && eq != std::string::npos) {
      name = arg.substr(0, eq);
      value = arg.substr(eq + 1);
    }
    Option* o = find(name);
    if (o == nullptr) {
      if (help) continue;
      throw UsageError("unknown option " + quoted(name));
    }
    if (o->value_name_.empty()) {
      if (value && !help) throw UsageError(name + " takes no value");
    } else if (!value) {
      if (i + 1 >= args.size()) {
        if (help) continue;
        throw UsageError(name + ": missing value " + o->value_name_);
      }
      value = args[++i];
    }
    values.push_back({o, name, value.value_or("")});
  }
}

void Parser::take_command(std::vector<std::string>& words, Parsed& out) const {
  if (!commands_.empty() && !words.empty()) {
    if (find_command(words[0]) == nullptr) {
      if (!out.help) {
        throw UsageError("unknown command " + quoted(words[0]) + "; commands: " + command_list());
      }
    } else {
      out.command = words[0];
      words.erase(words.begin());
    }
  }
  if (!out.help && !commands_.empty() && out.command.empty()) {
    throw UsageError("missing command; commands: " + command_list());
  }
}

void Parser::check_given(const std::vector<Given>& values, const std::string& command) {
  for (const Given& g : values) {
    const std::vector<std::string>& only = g.option->commands_;
    if (!only.empty() && std::find(only.begin(), only.end(), command) == only.end()) {
      throw UsageError(g.name + " is not an option of " + quoted(command));
    }
    if (!g.option->repeatable_ &&
        std::find(given_.begin(), given_.end(), g.option) != given_.end()) {
      throw UsageError(g.name + ": given twice");
    }
    given_.push_back(g.option);
  }
}

void Parser::check_arity(const Parsed& out) const {
  const Command* c = find_command(out.command);
  if (c == nullptr || c->arity == kAnyArity ||
      static_cast<int>(out.positional.size()) == c->arity) {
    return;
  }
  std::ostringstream m;
  m << c->name << " takes ";
  if (c->arity == 0) {
    m << "no arguments";
  } else {
    m << c->arity << " argument" << (c->arity == 1 ? "" : "s") << " " << c->args;
  }
  m << ", got " << out.positional.size();
  throw UsageError(m.str());
}

bool Parser::given(std::string_view name) const {
  for (const Option* o : given_) {
    if (std::find(o->names_.begin(), o->names_.end(), name) != o->names_.end()) return true;
  }
  return false;
}

std::string Parser::help(std::string_view command) const {
  if (help_text_) return *help_text_;
  std::ostringstream s;
  const Command* c = find_command(command);
  if (c == nullptr) {
    s << "usage: " << usage_ << "\n\n" << description_ << "\n";
    if (!commands_.empty()) {
      s << "\ncommands:\n";
      for (const Command& k : commands_) {
        std::string head = k.name + " " + k.args;
        head.resize(std::max<std::size_t>(head.size() + 1, 20), ' ');
        s << "  " << head << k.help << "\n";
      }
      s << "\n'" << prog_ << " COMMAND --help' shows a command's options.\n";
    }
  } else {
    s << "usage: " << prog_ << " " << c->name << (c->args.empty() ? "" : " ") << c->args
      << " [options]\n\n"
      << c->help << "\n";
  }
  s << "\noptions:\n";
  auto row = [&s](std::string head, const std::string& text) {
    head.resize(std::max<std::size_t>(head.size() + 1, 22), ' ');
    s << "  " << head << text << "\n";
  };
  for (const Option& o : options_) {
    if (c != nullptr && !o.commands_.empty() &&
        std::find(o.commands_.begin(), o.commands_.end(), c->name) == o.commands_.end()) {
      continue;
    }
    std::string head;
    for (const std::string& n : o.names_) head += (head.empty() ? "" : ", ") + n;
    if (!o.value_name_.empty()) head += " " + o.value_name_;
    row(head, o.help_);
  }
  row("-h, --help", "show help");
  return s.str();
}

}  // namespace tau::cli
