#pragma once
// The stream file of `tau-cell stream FILE.csv`: a header line `t,x,y,z`, then one point a
// line, t [s] strictly increasing, x y z [m, world]. '#' starts a comment (a whole line or the
// rest of one); blank lines are skipped; fields may have spaces around them; CRLF is fine.
// The whole file is checked before anything is sent.
#include <cstddef>
#include <istream>
#include <stdexcept>
#include <string>
#include <vector>

namespace tau::cell {

struct StreamPoint {
  double t_s = 0.0;
  double p[3] = {0.0, 0.0, 0.0};
  int line = 0;  ///< where it is in the file (1-based)
};

/// A bad stream file; what() is "FILE:LINE: what is wrong" ("FILE: ..." when no line is to
/// blame), line() the line (0 = none).
class StreamFileError : public std::runtime_error {
 public:
  StreamFileError(const std::string& what, int line) : std::runtime_error(what), line_(line) {}
  [[nodiscard]] int line() const noexcept { return line_; }

 private:
  int line_;
};

/// Parses a stream file read from `in`; `name` is the file name for the messages. Throws
/// StreamFileError: no header, a line without 4 values, a value that is not a finite number,
/// t not after the previous point's, no points at all.
[[nodiscard]] std::vector<StreamPoint> parse_stream_csv(std::istream& in, const std::string& name);

/// Opens and parses `path` (a file that cannot be read is a StreamFileError too).
[[nodiscard]] std::vector<StreamPoint> read_stream_file(const std::string& path);

/// Shifts every point by the same offset so that the first one is at `start` (--from-here).
void shift_to_start(std::vector<StreamPoint>& points, const double (&start)[3]) noexcept;

/// The stream's duration [s]: last t minus first t.
[[nodiscard]] double stream_duration_s(const std::vector<StreamPoint>& points) noexcept;

/// The largest time step between two points [s] (0 for fewer than two), and the index of the
/// point after it. A step longer than the controller's stream delay starves the stream.
struct StreamGap {
  double gap_s = 0.0;
  std::size_t after = 0;
};
[[nodiscard]] StreamGap stream_max_gap(const std::vector<StreamPoint>& points) noexcept;

}  // namespace tau::cell
