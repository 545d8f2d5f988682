#pragma once
// A DDS participant in another process (tests/dds/security_peer.cpp), for the security tests
// and the benchmark: Cyclone matches readers and writers of one process without asking the
// security plugins, so what a stranger can see is only tested from outside the process. The
// peer prints "key value" lines; this reads them with a bounded wait.
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

extern char** environ;

namespace tau::test {

/// Robot modes the benchmark's states carry for the echo peer (no real mode has them): answer
/// this state; end.
inline constexpr std::int32_t kEchoMode = 99;
inline constexpr std::int32_t kQuitMode = 100;

class PeerProcess {
 public:
  /// Starts `program` with `args` and this process's environment, `env` ("NAME=value") added
  /// or replacing; its stdout comes back through readline().
  PeerProcess(const std::string& program, const std::vector<std::string>& args,
              const std::vector<std::string>& env = {}) {
    int fds[2];
    if (::pipe(fds) != 0) throw std::runtime_error("pipe failed");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_addclose(&actions, fds[1]);
    std::vector<std::string> words{program};
    words.insert(words.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    std::vector<std::string> vars = env;
    for (char** e = environ; *e != nullptr; ++e) {
      const std::string var(*e);
      const std::string name = var.substr(0, var.find('='));
      const bool replaced = std::any_of(env.begin(), env.end(), [&](const std::string& v) {
        return v.compare(0, name.size() + 1, name + "=") == 0;
      });
      if (!replaced) vars.push_back(var);
    }
    std::vector<char*> envp;
    for (auto& v : vars) envp.push_back(v.data());
    envp.push_back(nullptr);
    const int rc = posix_spawn(&pid_, program.c_str(), &actions, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&actions);
    ::close(fds[1]);
    out_ = fds[0];
    if (rc != 0) {
      ::close(out_);
      throw std::runtime_error("cannot start " + program);
    }
  }
  ~PeerProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      (void)wait_exit(1000);
    }
    ::close(out_);
  }
  PeerProcess(const PeerProcess&) = delete;
  PeerProcess& operator=(const PeerProcess&) = delete;

  /// The next line of its stdout (without the newline), waiting up to timeout_ms; nullopt on
  /// timeout or end of output.
  std::optional<std::string> readline(int timeout_ms) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      const auto nl = buffer_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                            deadline - std::chrono::steady_clock::now())
                            .count();
      if (left <= 0) return std::nullopt;
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left)) <= 0) continue;
      char chunk[512];
      const ssize_t n = ::read(out_, chunk, sizeof chunk);
      if (n <= 0) return std::nullopt;
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }

  /// Reads "key value" lines until the peer ends its output or timeout_ms passes.
  std::map<std::string, std::string> results(int timeout_ms) {
    std::map<std::string, std::string> r;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                            deadline - std::chrono::steady_clock::now())
                            .count();
      const auto line = readline(static_cast<int>(std::max<long long>(left, 0)));
      if (!line) return r;
      const auto space = line->find(' ');
      r[line->substr(0, space)] = space == std::string::npos ? "" : line->substr(space + 1);
    }
  }

  /// Its exit status, waiting up to timeout_ms (-1: still running, or killed by a signal).
  int wait_exit(int timeout_ms) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        pid_ = 0;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      if (std::chrono::steady_clock::now() >= deadline) return -1;
      ::usleep(10'000);
    }
  }

 private:
  pid_t pid_ = 0;
  int out_ = -1;
  std::string buffer_;
};

}  // namespace tau::test
