#pragma once
// SPEC §7.2.1, appearance and function: the operator's checklist, one prompt
// per line, each answered pass or fail with a remark. The answers are on the
// record's `operator` stream; the results come from there (analysis.hpp).
#include <string>
#include <vector>

#include "navcal/server/jobs/phases.hpp"

namespace navcal::server::jobs {

struct ChecklistLine {
  std::string id;    ///< the result's axis, e.g. "case"; the prompt is "appearance.<id>"
  std::string text;  ///< what the operator checks
};

/// The §7.2.1 lines, in the order they are asked.
const std::vector<ChecklistLine>& appearance_checklist();

/// Asks every line of the checklist in turn; the job waits in
/// `awaiting_operator` for each answer (a person or a LIMS client answers).
void run_appearance(ProcedureContext& ctx, const PhaseProgress& progress);

}  // namespace navcal::server::jobs
