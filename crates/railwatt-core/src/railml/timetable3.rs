//! railML 3.x timetables (3.2 and later): the same content as a railML 2.x timetable,
//! read into the same [`Timetable`].
//!
//! - `validities/validity` with `bitmaskValidity@bitmask`, `@fromDate`, `@toDate`: the
//!   operating periods;
//! - `categories/category`: `@id`, `@code` (else `@name`, else `name@name`);
//! - `baseItineraries/baseItinerary/baseItineraryPoint` in `@sequenceNumber` order (document
//!   order where none is given): `@locationRef` (the operational point), `stop` (with
//!   `@minDwellTime`, an ISO duration) or `pass`, the `times` of the scope read (`arrival`
//!   and `departure` with `@time` and `@dayOffset`), and
//!   `followupSections/followupSection/trackRefs/trackRef@ref` (the tracks towards the
//!   next point);
//! - `itineraries/itinerary/range` in `@sequenceNumber` order: `@baseItineraryRef`, the
//!   points from `@start` to `@end` (all where not given), shifted by `@offset`;
//! - `operationalTrains/operationalTrain`: each `operationalTrainVariant` with
//!   `@itineraryRef`, `@validityRef`, `@offset`, and of its first
//!   `operationalTrainSection` the category (its `@categoryRef`, else that of its first
//!   `operationalTrainSectionPart`) and the formation
//!   (`operationalTrainSectionPart/formationInformation@formationRef`).
//!
//! The `times` are the point's children (railML 3.2) or those of its `stop` or `pass`
//! (railML 3.3).
//!
//! A variant is a train part; a train with one variant is one train of the train's id, a
//! train with several (for different validities) is one train per variant, `TRAIN/VARIANT`.
//! The scope `scheduled` reads the `operational` times, else the `commercial` ones; any
//! other scope is read as named.

use std::collections::HashMap;

use super::timetable::{child, children, Category, OcpKind, OcpTT, OperatingPeriod, Reader, Train, TrainPart};
use super::xml::Element;
use crate::error::Severity;

/// Seconds in a day.
const DAY_S: f64 = 86_400.0;

/// One base itinerary's points: (point id, its timetabled OCP without offsets).
type Points = Vec<(String, OcpTT)>;

/// One range of an itinerary.
struct Range {
    base: String,
    start: Option<String>,
    end: Option<String>,
    offset_s: f64,
    line: u32,
}

/// Read what the `<timetable>` element `tt` of a railML 3 file holds.
pub(super) fn read(
    r: &mut Reader<'_>,
    tt: Element<'_>,
    formations: Option<&Vec<String>>,
) -> (Vec<OperatingPeriod>, Vec<Category>, Vec<TrainPart>, Vec<Train>) {
    let periods: Vec<OperatingPeriod> =
        children(child(tt, "validities"), "validity").into_iter().filter_map(|e| validity(r, e)).collect();
    let categories: Vec<Category> =
        children(child(tt, "categories"), "category").into_iter().filter_map(|e| category(r, e)).collect();
    let mut bases: HashMap<String, Points> = HashMap::new();
    for el in children(child(tt, "baseItineraries"), "baseItinerary") {
        if let Some(id) = r.id(el) {
            let points = base_points(r, el, &id);
            bases.insert(id, points);
        }
    }
    let mut itineraries: HashMap<String, Vec<Range>> = HashMap::new();
    for el in children(child(tt, "itineraries"), "itinerary") {
        if let Some(id) = r.id(el) {
            let ranges = ranges(r, el, &id);
            itineraries.insert(id, ranges);
        }
    }
    let mut parts = Vec::new();
    let mut trains = Vec::new();
    for el in children(child(tt, "operationalTrains"), "operationalTrain") {
        let Some(train_id) = r.id(el) else { continue };
        let variants = children(Some(el), "operationalTrainVariant");
        if variants.is_empty() {
            r.problem(el.line(), &train_id, Severity::Error, "no <operationalTrainVariant>: nothing to run".into());
        }
        for v in &variants {
            let Some(variant_id) = r.id(*v) else { continue };
            let Some(ocps) = variant_ocps(r, *v, &variant_id, &itineraries, &bases) else { continue };
            // The first section's (or its first part's) category and formation.
            let section = child(*v, "operationalTrainSection");
            let part = section.and_then(|s| child(s, "operationalTrainSectionPart"));
            let category_ref = section.and_then(|s| s.attr("categoryRef")).or(part.and_then(|p| p.attr("categoryRef")));
            let category = category_ref.map(str::trim).and_then(|c| {
                if categories.iter().any(|k| k.id == c) {
                    return Some(c.to_string());
                }
                let msg = format!("@categoryRef `{c}` names no category of the timetable: ignored");
                r.problem(v.line(), &variant_id, Severity::Warning, msg);
                None
            });
            let operating_period = v.attr("validityRef").map(str::trim).and_then(|p| {
                if periods.iter().any(|k| k.id == p) {
                    return Some(p.to_string());
                }
                let msg = format!("validity `{p}` does not exist: the variant is taken to run every day");
                r.problem(v.line(), &variant_id, Severity::Warning, msg);
                None
            });
            let information = part.and_then(|p| child(p, "formationInformation"));
            let formation = information.and_then(|f| f.attr("formationRef")).map(|f| f.trim().to_string());
            if let (Some(f), Some(list), Some(at)) = (&formation, formations, information) {
                if !list.contains(f) {
                    let msg = format!("formation `{f}` does not exist in the file's rolling stock");
                    r.problem(at.line(), &variant_id, Severity::Error, msg);
                }
            }
            let id = if variants.len() == 1 { train_id.clone() } else { format!("{train_id}/{variant_id}") };
            trains.push(Train { id, line: el.line(), parts: vec![parts.len()] });
            parts.push(TrainPart { id: variant_id, line: v.line(), category, formation, operating_period, ocps });
        }
    }
    (periods, categories, parts, trains)
}

/// `validity`: its `bitmaskValidity`.
fn validity(r: &mut Reader<'_>, el: Element<'_>) -> Option<OperatingPeriod> {
    let id = r.id(el)?;
    let mut p = OperatingPeriod { id, start_day: None, end_day: None, bit_mask: None, weekdays: None };
    let Some(b) = child(el, "bitmaskValidity") else { return Some(p) };
    let date = |r: &mut Reader<'_>, name: &str| -> Option<i64> {
        let text = b.attr(name)?;
        let day = super::timetable::parse_date(text);
        if day.is_none() {
            let msg = format!("@{name} \"{text}\" is not a date (YYYY-MM-DD)");
            r.problem(b.line(), &p.id, Severity::Error, msg);
        }
        day
    };
    p.start_day = date(r, "fromDate");
    p.end_day = date(r, "toDate");
    p.bit_mask = b.attr("bitmask").map(|m| m.trim().to_string());
    if p.bit_mask.is_some() && p.start_day.is_none() {
        let msg = "@bitmask without a @fromDate: the mask is ignored".to_string();
        r.problem(b.line(), &p.id, Severity::Warning, msg);
    }
    Some(p)
}

fn category(r: &mut Reader<'_>, el: Element<'_>) -> Option<Category> {
    let id = r.id(el)?;
    let name = child(el, "name").and_then(|n| n.attr("name"));
    let code = el.attr("code").or(el.attr("name")).or(name).unwrap_or(&id).trim().to_string();
    Some(Category { id, code })
}

/// The `name` children of `el` in `@sequenceNumber` order (in document order where it is
/// missing: the n-th child counts as n; equal numbers keep document order).
fn in_sequence<'a>(el: Element<'a>, name: &'static str) -> Vec<Element<'a>> {
    let mut keyed: Vec<(f64, Element<'a>)> = children(Some(el), name)
        .into_iter()
        .enumerate()
        .map(|(i, e)| (e.attr("sequenceNumber").and_then(super::parse_number).unwrap_or(i as f64 + 1.0), e))
        .collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    keyed.into_iter().map(|(_, e)| e).collect()
}

/// A base itinerary's points in `@sequenceNumber` order, each as a timetabled OCP.
fn base_points(r: &mut Reader<'_>, el: Element<'_>, base: &str) -> Points {
    let points = in_sequence(el, "baseItineraryPoint");
    let mut out = Vec::with_capacity(points.len());
    for p in points {
        let Some(ocp) = p.attr("locationRef").map(str::trim).filter(|s| !s.is_empty()) else {
            let msg = "<baseItineraryPoint> without a @locationRef: dropped".to_string();
            r.problem(p.line(), base, Severity::Error, msg);
            continue;
        };
        let id = p.attr("id").unwrap_or("").trim().to_string();
        let o = point(r, p, base, ocp);
        out.push((id, o));
    }
    out
}

/// One base itinerary point as a timetabled OCP.
fn point(r: &mut Reader<'_>, p: Element<'_>, base: &str, ocp: &str) -> OcpTT {
    let stop = child(p, "stop");
    let kind = if stop.is_none() && child(p, "pass").is_some() { OcpKind::Pass } else { OcpKind::Stop };
    let times = r.times_v3(p);
    let time = |r: &mut Reader<'_>, name: &str| -> Option<f64> {
        let t = child(times?, name)?;
        let text = t.attr("time")?;
        let day = t.attr("dayOffset").and_then(super::parse_number).unwrap_or(0.0);
        let s = super::timetable::parse_time(text);
        if s.is_none() {
            let msg = format!("at OCP `{ocp}`: {name}@time \"{text}\" is not a time of day (hh:mm:ss): ignored");
            r.problem(t.line(), base, Severity::Error, msg);
        }
        s.map(|s| s + day * DAY_S)
    };
    let arrival_s = time(r, "arrival");
    let departure_s = time(r, "departure");
    let tracks = children(child(p, "followupSections"), "followupSection")
        .into_iter()
        .take(1)
        .flat_map(|f| children(child(f, "trackRefs"), "trackRef"))
        .filter_map(|t| t.attr("ref"))
        .map(|t| t.trim().to_string())
        .collect();
    let min_dwell_s = stop.and_then(|s| s.attr("minDwellTime")).and_then(super::timetable::parse_duration);
    OcpTT { ocp: ocp.to_string(), line: p.line(), kind, arrival_s, departure_s, tracks, min_dwell_s }
}

/// An itinerary's ranges in `@sequenceNumber` order.
fn ranges(r: &mut Reader<'_>, el: Element<'_>, itinerary: &str) -> Vec<Range> {
    let ranges = in_sequence(el, "range");
    let mut out = Vec::with_capacity(ranges.len());
    for g in ranges {
        let Some(base) = g.attr("baseItineraryRef").map(|b| b.trim().to_string()) else {
            r.problem(g.line(), itinerary, Severity::Error, "<range> without a @baseItineraryRef: dropped".into());
            continue;
        };
        let offset_s = offset_s(r, g, itinerary);
        let named = |a: &str| g.attr(a).map(|s| s.trim().to_string());
        out.push(Range { base, start: named("start"), end: named("end"), offset_s, line: g.line() });
    }
    out
}

/// An element's `@offset` (s, an ISO duration, negative with a leading `-`); 0 where
/// absent, a problem where unreadable.
fn offset_s(r: &mut Reader<'_>, el: Element<'_>, id: &str) -> f64 {
    let Some(text) = el.attr("offset").map(str::trim) else { return 0.0 };
    let (sign, rest) = match text.strip_prefix('-') {
        Some(rest) => (-1.0, rest),
        None => (1.0, text),
    };
    match super::timetable::parse_duration(rest) {
        Some(s) => sign * s,
        None => {
            let msg = format!("@offset \"{text}\" is not a duration (such as PT1H30M): taken as 0");
            r.problem(el.line(), id, Severity::Error, msg);
            0.0
        }
    }
}

/// A variant's timetabled OCPs: its itinerary's ranges of base itinerary points in order,
/// shifted by the range's and the variant's offsets, their times checked; None (with a
/// problem) where its itinerary does not exist.
fn variant_ocps(
    r: &mut Reader<'_>,
    v: Element<'_>,
    variant: &str,
    itineraries: &HashMap<String, Vec<Range>>,
    bases: &HashMap<String, Points>,
) -> Option<Vec<OcpTT>> {
    let it = v.attr("itineraryRef").map(str::trim).unwrap_or("");
    let Some(ranges) = itineraries.get(it) else {
        let msg = format!("itinerary `{it}` does not exist: the variant is dropped");
        r.problem(v.line(), variant, Severity::Error, msg);
        return None;
    };
    let variant_offset_s = offset_s(r, v, variant);
    let mut out: Vec<OcpTT> = Vec::new();
    for g in ranges {
        let Some(points) = bases.get(&g.base) else {
            let msg = format!("base itinerary `{}` does not exist: its range is dropped", g.base);
            r.problem(g.line, variant, Severity::Error, msg);
            continue;
        };
        let index = |id: &Option<String>, default: usize| -> Option<usize> {
            match id {
                None => Some(default),
                Some(id) => points.iter().position(|(p, _)| p == id),
            }
        };
        let (Some(from), Some(to)) = (index(&g.start, 0), index(&g.end, points.len().saturating_sub(1))) else {
            let msg = format!("a range's @start or @end names no point of base itinerary `{}`: dropped", g.base);
            r.problem(g.line, variant, Severity::Error, msg);
            continue;
        };
        for (_, p) in points.iter().take(to + 1).skip(from) {
            let mut o = p.clone();
            let shift = g.offset_s + variant_offset_s;
            o.arrival_s = o.arrival_s.map(|t| t + shift);
            o.departure_s = o.departure_s.map(|t| t + shift);
            match out.last_mut() {
                // Ranges that meet at a point share it.
                Some(last) if last.ocp == o.ocp => {
                    last.departure_s = o.departure_s.or(last.departure_s);
                    last.tracks.clone_from(&o.tracks);
                }
                _ => out.push(o),
            }
        }
    }
    let mut last_s = f64::NEG_INFINITY;
    for o in &mut out {
        r.check_times(variant, o, &mut last_s);
    }
    Some(out)
}
