#include <array>
#include <cstddef>
#include <utility>

#include "sawcal/hw/operator.hpp"

namespace sawcal::hw {
namespace {

constexpr const char* kLineTag = "operator: ";
constexpr const char* kTextSeparator = ": ";
/// Most digits an index may have (far above any prompt's).
constexpr std::size_t kMaxIndexDigits = 6U;
constexpr std::size_t kDecimalBase = 10U;

using Keyword = std::pair<Instruction, const char*>;
constexpr std::array<Keyword, 5> kKeywords = {{{Instruction::kPutProbeAway, "put-probe-away"},
                                               {Instruction::kPivot, "pivot"},
                                               {Instruction::kTouchTooth, "touch-tooth"},
                                               {Instruction::kTouchFace, "touch-face"},
                                               {Instruction::kMoveArm, "move-arm"}}};

const char* KeywordOf(Instruction instruction) {
  for (const Keyword& k : kKeywords) {
    if (k.first == instruction) {
      return k.second;
    }
  }
  return kKeywords[0].second;  // LCOV_EXCL_LINE every enumerator is listed
}

}  // namespace

std::string PromptLine(const Prompt& prompt) {
  // [impl->req~hw.prompt-line~1]
  return std::string(kLineTag) + KeywordOf(prompt.instruction) + " " + std::to_string(prompt.tooth) + kTextSeparator +
         prompt.text;
}

std::string ProgressLine(const PhaseProgress& progress) {
  // [impl->req~acquire.phase-progress~1]
  return "progress: phase " + std::to_string(progress.phase) + " of " + std::to_string(progress.phases) +
         " done: " + progress.name + " (" + progress.detail + ")";
}

std::optional<Prompt> ParsePromptLine(const std::string& line) {
  // [impl->req~hw.prompt-line~1]
  const std::size_t tag = line.find(kLineTag);
  if (tag == std::string::npos) {
    return std::nullopt;
  }
  const std::size_t word = tag + std::string(kLineTag).size();
  const std::size_t space = line.find(' ', word);
  const std::size_t separator = line.find(kTextSeparator, word);
  if ((space == std::string::npos) || (separator == std::string::npos) || (separator <= space + 1U) ||
      (separator - space - 1U > kMaxIndexDigits)) {
    return std::nullopt;
  }
  Prompt prompt;
  bool known = false;
  for (const Keyword& k : kKeywords) {
    if (line.compare(word, space - word, k.second) == 0) {
      prompt.instruction = k.first;
      known = true;
    }
  }
  if (!known) {
    return std::nullopt;
  }
  for (std::size_t i = space + 1U; i < separator; ++i) {
    if ((line[i] < '0') || (line[i] > '9')) {
      return std::nullopt;
    }
    prompt.tooth = (prompt.tooth * kDecimalBase) + static_cast<std::size_t>(line[i] - '0');
  }
  prompt.text = line.substr(separator + std::string(kTextSeparator).size());
  return prompt;
}

}  // namespace sawcal::hw
