// Fuzz target: the session reader and validator, then every pipeline step on
// whatever parses, and its verdict; the same bytes as an acceptance file and as
// a result document.
// Invariant: no crash, no hang, no sanitizer finding; a refusal always names a
// path and a reason; a success only holds finite numbers; a parsed acceptance
// file prints and reads back to the same limits; a result read back holds the
// frames of its kind, finite; a judged result written here reads back with its
// verdict and its saw pose.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "sawcal/calibration.hpp"
#include "sawcal/io.hpp"

namespace {

void Require(bool condition) {
  if (!condition) {
    std::abort();
  }
}

void CheckRefusal(const sawcal::InputError& e) { Require(!e.path.empty() && !e.reason.empty()); }

void CheckAcceptance(const std::string& text) {
  const sawcal::InputResult<sawcal::AcceptanceLimits> limits = sawcal::ParseAcceptance(text, "fuzz");
  if (!limits) {
    CheckRefusal(limits.error());
    return;
  }
  const sawcal::InputResult<sawcal::AcceptanceLimits> back =
      sawcal::ParseAcceptance(sawcal::AcceptanceToJson(*limits), "fuzz");
  Require(back.has_value());
  for (std::size_t i = 0U; i < sawcal::AcceptanceLimits::kCount; ++i) {
    Require(back->limits[i].value == limits->limits[i].value);
  }
}

void CheckResult(const std::string& text) {
  const sawcal::InputResult<sawcal::ResultDocument> doc = sawcal::ParseResult(text);
  if (!doc) {
    CheckRefusal(doc.error());
    return;
  }
  const bool saw = (doc->kind == sawcal::ResultKind::kCalibration) || (doc->kind == sawcal::ResultKind::kFrame);
  Require(doc->flange_T_saw.has_value() == saw);
  if (saw) {
    Require(doc->flange_T_saw->matrix().allFinite());
  }
  Require(doc->teeth_flange_p.has_value() == (doc->kind == sawcal::ResultKind::kCalibration));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  CheckAcceptance(text);
  CheckResult(text);
  const sawcal::InputResult<sawcal::Session> session = sawcal::ParseSession(text);
  if (!session) {
    CheckRefusal(session.error());
    return 0;
  }
  for (const sawcal::ToothMethod m : {sawcal::ToothMethod::kDirect, sawcal::ToothMethod::kElimination}) {
    sawcal::CalibrationOptions options;
    options.tspp = m;
    const sawcal::InputResult<sawcal::CalibrationReport> r = sawcal::Calibrate(*session, options);
    if (r) {
      Require(r->flange_T_saw.matrix().allFinite());
      Require(r->hand_eye.result.base_T_fixed.matrix().allFinite());
      Require(!sawcal::CalibrationReportToJson(*r).empty());
      const sawcal::Verdict v = sawcal::JudgeCalibration(*session, *r, options, sawcal::AcceptanceLimits{});
      Require(!v.checks.empty());
      const sawcal::Provenance provenance{"0", "s", sawcal::Sha256Hex(text), {"\xff"}};
      const std::string judged = sawcal::CalibrationReportToJson(*r, v, provenance);
      const sawcal::InputResult<sawcal::ResultDocument> back = sawcal::ParseResult(judged);
      if (back) {
        Require(back->accepted == v.accepted);
        Require(back->flange_T_saw->isApprox(r->flange_T_saw, 1e-12));
      } else {
        // The reader checks frames as a session's: only a frame beyond the
        // physical range (10 m) may be written yet not read back.
        Require(back.error().reason.find("outside the physical range") != std::string::npos);
      }
    } else {
      CheckRefusal(r.error());
    }
  }
  const sawcal::InputResult<sawcal::PivotReport> p = sawcal::RunPivot(*session);
  if (p) {
    Require(p->result.probe_p_tip.allFinite() && std::isfinite(p->result.rms_error_mm));
  } else {
    CheckRefusal(p.error());
  }
  const sawcal::InputResult<sawcal::HandEyeReport> h = sawcal::RunHandEye(*session, sawcal::CalibrationOptions{});
  if (h) {
    Require(h->result.flange_T_mounted.matrix().allFinite());
  } else {
    CheckRefusal(h.error());
  }
  // Whatever parsed serialises and parses again.
  Require(sawcal::ParseSession(sawcal::SerializeSession(*session)).has_value());
  return 0;
}
