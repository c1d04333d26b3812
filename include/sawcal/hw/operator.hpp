// sawcal — the person at the robot, as the acquisition sees them: it shows an
// instruction ("pivot the probe", "touch tooth 2 with the probe", "put the probe
// away") and reads the result from the tracker; it never waits for a key press.
// The integrator's UI implements it; the simulation's operator follows it.
#ifndef SAWCAL_HW_OPERATOR_HPP
#define SAWCAL_HW_OPERATOR_HPP

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal::hw {

enum class Instruction : std::uint8_t {
  kPutProbeAway,  ///< the probe is not needed (hand–eye stations, arm moving)
  kPivot,         ///< seat the probe tip in the pivot dimple and tilt it around
  kTouchTooth,    ///< hold the probe tip still on tooth `tooth` (0 = p1)
  /// hold the probe tip still on the blade's face: point `tooth` of the face
  /// (0 = the first; a fixed mark, or anywhere on the face for a single touch)
  kTouchFace,
  /// hand-guided acquisition: move the arm by hand (free-drive) to a pose
  /// unlike the recorded ones and hold it still (`tooth`: the station tried)
  kMoveArm,
};

struct Prompt {
  Instruction instruction{Instruction::kPutProbeAway};
  std::size_t tooth{0U};
  std::string text;  ///< what a UI shows
};

/// A phase of the acquisition ended: the hand–eye stations, the pivot, each
/// tooth, each point of the blade face, in that order (a phase found complete
/// in a resumed session ends at once).
struct PhaseProgress {
  std::size_t phase{0U};   ///< 1-based, in the order above
  std::size_t phases{0U};  ///< how many the acquisition has
  std::string name;        ///< "hand-eye", "pivot", "tooth p2", "face point 1", "face touch 3"
  std::string detail;      ///< what it recorded ("30 of 30 stations, 2 skipped")
};

class Operator {
 public:
  Operator() = default;
  Operator(const Operator&) = delete;
  Operator& operator=(const Operator&) = delete;
  Operator(Operator&&) = delete;
  Operator& operator=(Operator&&) = delete;
  virtual ~Operator() = default;
  virtual void Show(const Prompt& prompt) = 0;
  /// Whether the person has asked to stop (a terminal's `q`); the acquisition
  /// asks before each station and each frame or read it waits on, and stops
  /// with the session holding what was accepted. The default never stops.
  [[nodiscard]] virtual bool StopRequested() { return false; }
  /// Told once at the end of each phase (a terminal prints it); the default
  /// shows nothing.
  // [impl->req~acquire.phase-progress~1]
  virtual void Progress(const PhaseProgress& /*progress*/) {}
};

/// A prompt as one line of text, the form a terminal shows it in and a
/// simulated person reads it back from: "operator: KEYWORD INDEX: TEXT", with
/// KEYWORD put-probe-away, pivot, touch-tooth, touch-face or move-arm and INDEX the
/// prompt's `tooth` in decimal (no newline; TEXT as given).
// [impl->req~hw.prompt-line~1]
[[nodiscard]] std::string PromptLine(const Prompt& prompt);

/// The prompt a line holds: the first "operator: " in it and what follows, as
/// PromptLine writes it (the text up to the line's end); none for any other line.
// [impl->req~hw.prompt-line~1]
[[nodiscard]] std::optional<Prompt> ParsePromptLine(const std::string& line);

/// A phase's end as one line: "progress: phase I of N done: NAME (DETAIL)" (no
/// newline; no "operator: " in it unless DETAIL holds it, so ParsePromptLine
/// does not take it for a prompt).
// [impl->req~acquire.phase-progress~1]
[[nodiscard]] std::string ProgressLine(const PhaseProgress& progress);

}  // namespace sawcal::hw

#pragma GCC visibility pop

#endif  // SAWCAL_HW_OPERATOR_HPP
