#pragma once
// One small command-line parser for the tools and tau-controller: long and short options with
// values (`--poses 50`, `--poses=50`, `-i vcan0`), flags, typed values (integers with a range,
// finite numbers, strings, comma lists), -h/--help, subcommands with their own options and
// argument counts, and one way to report bad usage: "<prog>: <what> (see --help)" on stderr
// and exit status 2 (usage_error()).
//
// Not real-time: parsing allocates and throws UsageError.
//
//   tau::cli::Parser p("tau-controller", "tau-controller [options]", "The TAU robot controller.");
//   std::string config_file;
//   std::uint32_t domain = 0;
//   bool check = false;
//   p.string("-c, --config", "FILE", config_file, "configuration file");
//   p.integer("--domain", "N", domain, 0, 232, "DDS domain");
//   p.flag("--check", check, "validate the configuration and exit");
//   try {
//     const tau::cli::Parsed args = p.parse(argc, argv);
//     if (args.help) { std::cout << p.help(); return 0; }
//   } catch (const tau::cli::UsageError& e) {
//     return tau::cli::usage_error(p.prog(), e);
//   }
#include <concepts>
#include <cstdint>
#include <deque>
#include <functional>
#include <iosfwd>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace tau::cli {

/// Exit status for bad usage.
inline constexpr int kUsageExit = 2;

/// Bad usage: what() says what is wrong ("--poses: 'many' is not an integer in 1..100000").
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Prints "<prog>: <what> (see --help)" on `err` (std::cerr when null) and returns kUsageExit.
int usage_error(std::string_view prog, const UsageError& error, std::ostream* err = nullptr);

// ---- value parsers (throw UsageError naming `what`, usually the option) ----------------------

/// A decimal integer in [min, max] ("--nodes: '0' is not an integer in 1..127").
[[nodiscard]] long long parse_integer(std::string_view what, std::string_view text, long long min,
                                      long long max);
/// A finite number in [min, max] (leading '+' allowed): "'x' is not a number", "'1e400' is out
/// of range", "'nan' must be a finite number", "'2' is not a number in 0..1".
[[nodiscard]] double parse_number(std::string_view what, std::string_view text,
                                  double min = -std::numeric_limits<double>::infinity(),
                                  double max = std::numeric_limits<double>::infinity());
/// The comma-separated entries of `text` ("1,2,3"); an empty entry is an error.
[[nodiscard]] std::vector<std::string_view> split_list(std::string_view what,
                                                       std::string_view text);
/// A comma list of integers in [min, max]; with `ranges`, entries "A-B" expand to A..B.
[[nodiscard]] std::vector<long long> parse_integer_list(std::string_view what,
                                                        std::string_view text, long long min,
                                                        long long max, bool ranges = false);

// ---- the parser --------------------------------------------------------------------------------

/// One declared option; the Parser's add functions return it to refine it.
class Option {
 public:
  /// May be given more than once (each value applied in order); otherwise twice is an error.
  Option& repeatable() noexcept {
    repeatable_ = true;
    return *this;
  }
  /// Allowed only with these subcommands (default: every command).
  Option& only_for(std::vector<std::string> commands) {
    commands_ = std::move(commands);
    return *this;
  }

 private:
  friend class Parser;
  std::vector<std::string> names_;  // "-c", "--config"
  std::string value_name_;          // empty for a flag
  std::string help_;
  std::function<void(std::string_view)> apply_;
  std::vector<std::string> commands_;
  bool repeatable_ = false;
};

/// What parse() found besides the options it applied.
struct Parsed {
  bool help = false;                    ///< -h/--help was given (nothing was validated)
  std::string command;                  ///< the subcommand, when the parser declares commands
  std::vector<std::string> positional;  ///< the other words, in order (after the command)
};

/// Takes any number of positional arguments (Parser::command).
inline constexpr int kAnyArity = -1;

class Parser {
 public:
  /// `prog` names the program in messages; `usage` is the usage line without "usage: " and
  /// `description` the paragraph under it, both for the generated help().
  explicit Parser(std::string prog, std::string usage = {}, std::string description = {});

  [[nodiscard]] const std::string& prog() const noexcept { return prog_; }

  /// Replaces the generated help() by a fixed text.
  void set_help(std::string text) { help_text_ = std::move(text); }

  /// A subcommand with `arity` positional arguments (kAnyArity: not checked), shown as `args`.
  Parser& command(std::string name, std::string args, int arity, std::string help);

  /// An option without a value. `names`: "-c, --check", "--json".
  Option& flag(std::string_view names, bool& out, std::string help = {});
  /// A flag that runs `apply` each time it is given.
  Option& flag(std::string_view names, std::function<void()> apply, std::string help = {});
  /// An option with a value that `apply` parses and stores (it may throw UsageError).
  Option& option(std::string_view names, std::string value_name,
                 std::function<void(std::string_view)> apply, std::string help = {});
  /// A string value (T = std::string or std::optional<std::string>).
  template <typename T>
  Option& string(std::string_view names, const std::string& value_name, T& out,
                 const std::string& help = {}) {
    return option(
        names, value_name, [&out](std::string_view v) { out = std::string(v); }, help);
  }
  /// An integer value in [min, max] (T integral, or std::optional of one).
  template <typename T>
  Option& integer(std::string_view names, const std::string& value_name, T& out, long long min,
                  long long max, const std::string& help = {}) {
    using V = typename Unwrap<T>::type;
    static_assert(std::is_integral_v<V>, "integer() stores into an integral type");
    const std::string what = primary(names);
    return option(
        names, value_name,
        [&out, what, min, max](std::string_view v) {
          out = static_cast<V>(parse_integer(what, v, min, max));
        },
        help);
  }
  /// A finite number in [min, max] (T = double or std::optional<double>).
  template <typename T>
  Option& number(std::string_view names, const std::string& value_name, T& out,
                 const std::string& help = {},
                 double min = -std::numeric_limits<double>::infinity(),
                 double max = std::numeric_limits<double>::infinity()) {
    const std::string what = primary(names);
    return option(
        names, value_name,
        [&out, what, min, max](std::string_view v) { out = parse_number(what, v, min, max); },
        help);
  }

  /// Parses argv[1..argc): applies each option's value in order and returns the rest. "--" ends
  /// the options; "-" and negative numbers ("-0.5") are positional. Throws UsageError: unknown
  /// option or command, missing or unexpected value, an option given twice, an option of
  /// another command, a wrong number of arguments. With -h/--help anywhere it returns
  /// help = true (and the command if one was named) and applies nothing.
  [[nodiscard]] Parsed parse(int argc, const char* const* argv);
  [[nodiscard]] Parsed parse(const std::vector<std::string>& args);

  /// Whether the option (any of its names) was given in the last parse().
  [[nodiscard]] bool given(std::string_view name) const;

  /// The help text: the fixed one, or generated from the declarations (for one command: its
  /// usage and the options allowed with it).
  [[nodiscard]] std::string help(std::string_view command = {}) const;

 private:
  template <typename T>
  struct Unwrap {
    using type = T;
  };
  template <typename T>
  struct Unwrap<std::optional<T>> {
    using type = T;
  };
  struct Command {
    std::string name;
    std::string args;
    int arity = 0;
    std::string help;
  };

  static std::string primary(std::string_view names);  // the long name, else the first
  Option& add(std::string_view names, std::string value_name, std::string help,
              std::function<void(std::string_view)> apply);
  [[nodiscard]] Option* find(std::string_view name);
  [[nodiscard]] const Command* find_command(std::string_view name) const;
  [[nodiscard]] std::string command_list() const;

  /// One option as given on the command line, applied once the whole line is checked.
  struct Given {
    Option* option;
    std::string name;
    std::string value;
  };
  /// The steps of parse(): split `args` into options (with their values) and words; take the
  /// command from the words; check each option against the command and repeats; check the
  /// command's argument count.
  void scan(const std::vector<std::string>& args, bool help, std::vector<Given>& values,
            std::vector<std::string>& words);
  void take_command(std::vector<std::string>& words, Parsed& out) const;
  void check_given(const std::vector<Given>& values, const std::string& command);
  void check_arity(const Parsed& out) const;

  std::string prog_;
  std::string usage_;
  std::string description_;
  std::optional<std::string> help_text_;
  std::deque<Option> options_;  // stable addresses for the returned references
  std::vector<Command> commands_;
  std::vector<const Option*> given_;
};

}  // namespace tau::cli
