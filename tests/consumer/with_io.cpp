// Uses sawcal::io (and through it the pipeline): calibrates a session file,
// writes the judged result and reads it back with ParseResult. Exits 0 when
// the saw frame read back is the one calibrated and is within 2 mm of the
// flange_T_saw translation given on the command line.
//
//   with_io SESSION X Y Z
//
// Also compiled and linked by pkg-config alone (tools/package.sh).
// [utest->req~package.cmake~1] [utest->req~package.pkg-config~1] [utest->req~package.deb~1]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "sawcal/io.hpp"
#include "sawcal/version.hpp"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: with_io SESSION X Y Z\n");
    return 2;
  }
  const sawcal::InputResult<std::string> text = sawcal::ReadTextFile(argv[1], sawcal::kMaxSessionBytes);
  if (!text) {
    std::fprintf(stderr, "with_io: %s\n", text.error().reason.c_str());
    return 1;
  }
  const sawcal::InputResult<sawcal::Session> session = sawcal::ParseSession(*text);
  if (!session) {
    std::fprintf(stderr, "with_io: %s: %s\n", session.error().path.c_str(), session.error().reason.c_str());
    return 1;
  }
  const sawcal::CalibrationOptions options;
  const sawcal::InputResult<sawcal::CalibrationReport> report = sawcal::Calibrate(*session, options);
  if (!report) {
    std::fprintf(stderr, "with_io: %s: %s\n", report.error().path.c_str(), report.error().reason.c_str());
    return 1;
  }
  const sawcal::Verdict verdict = sawcal::JudgeCalibration(*session, *report, options, sawcal::AcceptanceLimits{});
  sawcal::Provenance provenance;
  provenance.sawcal_version = sawcal::kVersion;
  provenance.session_file = argv[1];
  provenance.session_sha256 = sawcal::Sha256Hex(*text);
  const std::string json = sawcal::CalibrationReportToJson(*report, verdict, provenance);
  const sawcal::InputResult<sawcal::ResultDocument> back = sawcal::ParseResult(json);
  if (!back || !back->flange_T_saw) {
    std::fprintf(stderr, "with_io: the result did not read back\n");
    return 1;
  }
  const double round_trip = (back->flange_T_saw->matrix() - report->flange_T_saw.matrix()).norm();
  const sawcal::Vec3 expected(std::strtod(argv[2], nullptr), std::strtod(argv[3], nullptr),
                              std::strtod(argv[4], nullptr));
  const double tcp_error = (back->flange_T_saw->translation() - expected).norm();
  if (!(round_trip < 1e-9) || !(tcp_error < 2.0) || (back->accepted != verdict.accepted) ||
      (back->sawcal_version != sawcal::kVersion)) {
    std::fprintf(stderr, "with_io: round trip %g, TCP off by %g mm, accepted %d/%d\n", round_trip, tcp_error,
                 static_cast<int>(back->accepted), static_cast<int>(verdict.accepted));
    return 1;
  }
  std::printf("with_io: TCP within %.3f mm, result read back (accepted: %s)\n", tcp_error,
              back->accepted ? "yes" : "no");
  return 0;
}
