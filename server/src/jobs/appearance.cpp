#include "navcal/server/jobs/appearance.hpp"

namespace navcal::server::jobs {

const std::vector<ChecklistLine>& appearance_checklist() {
  static const std::vector<ChecklistLine> lines{
      {"case", "The case is intact: no dents, cracks or rust"},
      {"label", "The label is legible: name, model, specification, maker, serial number and date"},
      {"display", "The display (indicators) can be read"},
      {"controls", "The controls and connectors work"},
      {"gnss_fix", "The terminal obtains a GNSS fix"},
      {"data_output", "The data output works"},
  };
  return lines;
}

void run_appearance(ProcedureContext& ctx, const PhaseProgress& progress) {
  const auto& lines = appearance_checklist();
  for (std::size_t i = 0; i < lines.size(); ++i) {
    progress(static_cast<double>(i) / static_cast<double>(lines.size()), "asking the operator: " + lines[i].text);
    prompt_phase(ctx, Item::Appearance, {"appearance." + lines[i].id, lines[i].text, {"pass", "fail"}});
  }
  progress(1.0, "checklist answered");
}

}  // namespace navcal::server::jobs
