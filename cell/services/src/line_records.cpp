#include "cell/services/line_records.hpp"

#include <array>
#include <cassert>

#include <fmt/format.h>

#include "cell/services/cell_faults.hpp"

namespace cell::services {

// What the last cycle showed of each fault, so that a start and a recovery are each told once.
struct LineRecords::Faults {
  std::array<bool, plc_io::fault_code_count> active{};  // [code - 1], as last seen
  bool safe_state = false;
};

LineRecords::LineRecords(const RecordsConfig& config, const StartInfo& start, Records::Publish publish)
    : faults_(std::make_unique<Faults>()) {
  records_ = std::make_unique<Records>(std::make_unique<EventStore>(config.db, EventStore::Access::cell), config,
                                       std::move(publish));
  records_->start(start);
  if (config.pictures) pictures_ = std::make_unique<Pictures>(picture_config_of(config));
}

// The pictures first (their last clip closes), then the records (their stop event).
LineRecords::~LineRecords() { pictures_.reset(); }

void LineRecords::begin_batch(std::uint32_t batch, const plc_io::Clock& clock, RecipeInfo recipe) {
  if (batch > 0 && recipe.name != recipe_.name) recipe_changed(recipe, "line (next product)");
  batch_ = batch;
  clock_ = &clock;
  recipe_ = std::move(recipe);
  *faults_ = Faults{};
}

void LineRecords::end_batch() {
  records_->flush();
  if (pictures_) pictures_->end_of_stream();
  clock_ = nullptr;
}

void LineRecords::recipe_changed(RecipeInfo recipe, const std::string& who) {
  records_->event("recipe_change", who,
                  fmt::format("{} ({}, version {}) -> {} ({}, version {})", recipe_.name, recipe_.number,
                              recipe_.version, recipe.name, recipe.number, recipe.version),
                  recipe.name);
  recipe_ = std::move(recipe);
}

void LineRecords::note_fault(bool now, bool& before, const std::string& what) {
  if (now == before) return;
  before = now;
  if (!now) {
    records_->event("recovery", "", what, recipe_.name);
    return;
  }
  std::string detail = what;
  if (pictures_ && clock_) {
    const std::string clip = pictures_->on_fault(clock_->now(), records_->next_seq());
    if (!clip.empty()) detail += "; clip " + clip;
  }
  records_->event("fault", "", detail, recipe_.name);
}

void LineRecords::watch(const plc_io::FaultTable& faults, bool safe_state) {
  Faults& was = *faults_;
  for (const FaultText& t : fault_texts()) {
    if (t.code == plc_io::FaultCode::record) continue;
    const std::size_t code = static_cast<std::size_t>(t.code);
    // Once a cycle on the frame thread: the text is made only when the fault starts or ends.
    if (faults.is_active(t.code) == was.active[code - 1]) continue;
    note_fault(!was.active[code - 1], was.active[code - 1], fmt::format("{} (fault code {}): {}", t.name, code, t.title));
  }
  note_fault(safe_state, was.safe_state, "safe_state: every part is rejected as not inspected");
}

void LineRecords::on_frame(const camera::Frame& frame) {
  if (pictures_) pictures_->on_frame(frame);
}

void LineRecords::on_verdict(const line::PartEvent& e, const camera::Frame* frame, const line::Inspection* in) {
  PartView v;
  v.event = e;
  if (in) {
    for (const line::DefectMm& d : in->defects)
      v.defects.push_back({{double(d.box_px.x), double(d.box_px.y), double(d.box_px.width), double(d.box_px.height)},
                           d.area_mm2});
    if (in->located) v.outline = BoxPx{in->outline_px.x, in->outline_px.y, in->outline_px.width, in->outline_px.height};
  }
  if (frame) v.image = frame->image;
  view_ = std::move(v);
}

std::uint64_t LineRecords::record(const line::PartEvent& e) {
  PartRecord r;
  r.batch = batch_;
  r.recipe = recipe_.name;
  r.recipe_number = recipe_.number;
  r.recipe_version = recipe_.version;
  r.method = recipe_.method;
  r.event = e;
  PartView v = view_ && view_->event.sequence == e.sequence ? std::move(*view_) : PartView{};
  view_.reset();
  r.defects = v.defects;
  r.outline = v.outline;
  const std::uint64_t seq = records_->next_seq();
  if (pictures_) {
    v.seq = seq;
    v.event = e;
    v.recipe = recipe_.name;
    const PicturePlan plan = pictures_->on_part(std::move(v));
    r.picture = plan.picture;
    r.clip = plan.clip;
  }
  [[maybe_unused]] const std::uint64_t given = records_->submit(std::move(r));
  assert(given == seq);  // parts are handed over on this thread only
  return seq;
}

void LineRecords::on_fired(std::uint64_t part_id, plc_io::TimeNs fired, bool output_took_it) {
  records_->fired(batch_, part_id, plc_io::s_from_ns(fired), output_took_it);
}

void LineRecords::on_confirmation(std::uint64_t part_id, bool confirmed, plc_io::TimeNs at) {
  records_->confirmation(batch_, part_id, confirmed, plc_io::s_from_ns(at));
}

}  // namespace cell::services
