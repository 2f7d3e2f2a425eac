//! How a cut is made in passes: the contact events of each cut, the pauses between them, and
//! which way the blade moves while it is in the wood — measured alike on a real and a
//! synthetic root, so the thick-stock regime (several short passes, the operator backing out
//! while the rod still bears on the blade) can be compared.
//!
//! Contact is judged per 10 Hz row by the F/T estimator of `crate::dataset::ft` on both
//! sides: on a real root from the fixture log aligned to the cut
//! (`crate::sim2real::detect::labels::ft_labels`, LVL only: the other specimens' logs hold no
//! cutting force), on a synthetic root from the simulated F/T in `contact.csv`. The events are
//! those of the blade-force estimate ([`events`]: runs of contact rows, gaps of up to two rows
//! merged, single rows dropped), so a one-window dropout does not split a pass. The blade's
//! feed coordinate is its horizontal position (forward kinematics of the recorded joints) along
//! the direction it moved in the second before the first contact; a contact row of an event
//! moves *forward* or *back* when that coordinate changes faster than [`MOVING_M_PER_S`] either
//! way (central difference).

use crate::sim2real::blade_force::events;
use serde::{Deserialize, Serialize};

/// Feed speed above which a row counts as moving (either way), m/s.
pub const MOVING_M_PER_S: f64 = 0.005;
/// Rows before the first contact over which the feed direction is taken (1 s at 10 Hz).
const DIRECTION_ROWS: usize = 10;

/// One cut, as the pass statistics need it.
#[derive(Clone, Debug, PartialEq)]
pub struct CutTrace {
    /// Row times, s.
    pub time_s: Vec<f64>,
    /// Contact per row.
    pub contact: Vec<bool>,
    /// Force per row (the F/T 0.1 s mean |F|), N; NaN where unknown.
    pub force_n: Vec<f64>,
    /// Blade position per row in the horizontal plane (base x, y), m.
    pub blade_xy_m: Vec<[f64; 2]>,
}

/// What one cut's passes were.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CutPasses {
    /// Contact events, as (first row, last row) ([`events`]).
    pub events: Vec<(usize, usize)>,
    /// From the first contact row to the end of the last, s (`None` without contact).
    pub first_to_last_s: Option<f64>,
    /// Between consecutive events, s.
    pub gaps_s: Vec<f64>,
    /// Contact rows within the events with the blade moving forward / still / back.
    pub rows_forward_still_back: [usize; 3],
    /// Sum of the force over forward / back contact rows with a known force, N, and their counts.
    pub force_forward_n: (f64, usize),
    /// As `force_forward_n`, back rows.
    pub force_back_n: (f64, usize),
}

/// The passes of one cut.
pub fn cut_passes(c: &CutTrace) -> CutPasses {
    let n = c.time_s.len().min(c.contact.len()).min(c.force_n.len()).min(c.blade_xy_m.len());
    let mut out = CutPasses { events: events(&c.contact[..n]).into_iter().map(|(a, b)| (a, b - 1)).collect(), ..Default::default() };
    let (Some(&(first, _)), Some(&(_, last))) = (out.events.first(), out.events.last()) else { return out };
    let step = row_step_s(&c.time_s[..n]);
    out.first_to_last_s = Some(c.time_s[last] - c.time_s[first] + step);
    out.gaps_s = out.events.windows(2).map(|w| c.time_s[w[1].0] - c.time_s[w[0].1] - step).collect();
    let from = first.saturating_sub(DIRECTION_ROWS);
    let d = [c.blade_xy_m[first][0] - c.blade_xy_m[from][0], c.blade_xy_m[first][1] - c.blade_xy_m[from][1]];
    let norm = d[0].hypot(d[1]);
    if !(norm > 1e-6) {
        return out;
    }
    let feed: Vec<f64> = c.blade_xy_m[..n].iter().map(|p| (p[0] * d[0] + p[1] * d[1]) / norm).collect();
    let rows: Vec<usize> = out.events.iter().flat_map(|&(a, b)| a..=b).filter(|&k| c.contact[k]).collect();
    for k in rows {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        let dt = c.time_s[b] - c.time_s[a];
        let v = if dt > 0.0 { (feed[b] - feed[a]) / dt } else { 0.0 };
        let f = c.force_n[k];
        if v > MOVING_M_PER_S {
            out.rows_forward_still_back[0] += 1;
            if f.is_finite() {
                out.force_forward_n.0 += f;
                out.force_forward_n.1 += 1;
            }
        } else if v < -MOVING_M_PER_S {
            out.rows_forward_still_back[2] += 1;
            if f.is_finite() {
                out.force_back_n.0 += f;
                out.force_back_n.1 += 1;
            }
        } else {
            out.rows_forward_still_back[1] += 1;
        }
    }
    out
}

/// The median time between rows (0.1 s in the dataset), s.
fn row_step_s(t: &[f64]) -> f64 {
    median(t.windows(2).map(|w| w[1] - w[0]).filter(|d| d.is_finite() && *d > 0.0).collect()).unwrap_or(0.0)
}

/// The pass statistics of a group of cuts (one specimen of one root).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PassStats {
    /// Cuts.
    pub cuts: usize,
    /// Contact events per cut, mean over the cuts.
    pub events_per_cut: f64,
    /// Median over the cuts with contact of the time from the first contact to the end of the last, s.
    pub first_to_last_s: Option<f64>,
    /// Median time between consecutive events, s (`None` when no cut has two).
    pub gap_s: Option<f64>,
    /// Share of the contact rows with the blade moving back.
    pub back_share: Option<f64>,
    /// Mean force on contact rows moving forward, N.
    pub force_forward_n: Option<f64>,
    /// Mean force on contact rows moving back, N.
    pub force_back_n: Option<f64>,
}

fn median(v: Vec<f64>) -> Option<f64> {
    Some(crate::eval::metrics::median(v)).filter(|m| !m.is_nan())
}

/// The statistics of `cuts` (`None` for an empty group).
pub fn stats(cuts: &[CutPasses]) -> Option<PassStats> {
    if cuts.is_empty() {
        return None;
    }
    let rows = cuts.iter().fold([0usize; 3], |a, c| std::array::from_fn(|k| a[k] + c.rows_forward_still_back[k]));
    let total = rows.iter().sum::<usize>();
    let mean = |f: &dyn Fn(&CutPasses) -> (f64, usize)| {
        let (s, n) = cuts.iter().map(f).fold((0.0, 0usize), |a, b| (a.0 + b.0, a.1 + b.1));
        (n > 0).then(|| s / n as f64)
    };
    Some(PassStats {
        cuts: cuts.len(),
        events_per_cut: cuts.iter().map(|c| c.events.len()).sum::<usize>() as f64 / cuts.len() as f64,
        first_to_last_s: median(cuts.iter().filter_map(|c| c.first_to_last_s).collect()),
        gap_s: median(cuts.iter().flat_map(|c| c.gaps_s.iter().copied()).collect()),
        back_share: (total > 0).then(|| rows[2] as f64 / total as f64),
        force_forward_n: mean(&|c| c.force_forward_n),
        force_back_n: mean(&|c| c.force_back_n),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cut fed along −y at 40 mm/s, in contact on rows 3–5 (forward, 20 N) and again on rows
    /// 9–11 while it backs out (+y, 10 N), rows at 0.1 s.
    fn two_passes() -> CutTrace {
        let y: Vec<f64> = (0..14).map(|k: i32| if k <= 6 { -0.004 * k as f64 } else { -0.024 + 0.004 * (k - 6) as f64 }).collect();
        let contact: Vec<bool> = (0..14).map(|k| (3..=5).contains(&k) || (9..=11).contains(&k)).collect();
        CutTrace {
            time_s: (0..14).map(|k| 0.1 * k as f64).collect(),
            force_n: contact
                .iter()
                .enumerate()
                .map(|(k, &c)| {
                    if !c {
                        0.0
                    } else if k < 7 {
                        20.0
                    } else {
                        10.0
                    }
                })
                .collect(),
            contact,
            blade_xy_m: y.iter().map(|&y| [0.0, y]).collect(),
        }
    }

    #[test]
    fn events_gaps_and_the_way_the_blade_moves_in_contact_are_read_from_the_rows() {
        let p = cut_passes(&two_passes());
        assert_eq!(p.events, vec![(3, 5), (9, 11)]);
        assert!((p.first_to_last_s.unwrap() - 0.9).abs() < 1e-9, "{:?}", p.first_to_last_s);
        assert_eq!(p.gaps_s.len(), 1);
        assert!((p.gaps_s[0] - 0.3).abs() < 1e-9, "{:?}", p.gaps_s);
        // Rows 3–5 move forward (the feed direction is the motion before row 3), rows 9–11 back.
        assert_eq!(p.rows_forward_still_back, [3, 0, 3]);
        let s = stats(&[p, cut_passes(&CutTrace { contact: vec![false; 14], ..two_passes() })]).unwrap();
        assert_eq!(s.cuts, 2);
        assert!((s.events_per_cut - 1.0).abs() < 1e-12);
        assert_eq!(s.back_share, Some(0.5));
        assert_eq!(s.force_forward_n, Some(20.0));
        assert_eq!(s.force_back_n, Some(10.0));
        assert!((s.first_to_last_s.unwrap() - 0.9).abs() < 1e-9, "the cut without contact does not enter the median");
        assert!((s.gap_s.unwrap() - 0.3).abs() < 1e-9);
    }

    #[test]
    fn a_dropout_of_up_to_two_rows_does_not_split_a_pass_and_a_lone_row_is_no_event() {
        let mut c = two_passes().contact;
        c[4] = false; // a one-window dropout inside the first pass
        let p = cut_passes(&CutTrace { contact: c.clone(), ..two_passes() });
        assert_eq!(p.events, vec![(3, 5), (9, 11)], "three rows apart: two passes");
        assert_eq!(p.rows_forward_still_back, [2, 0, 3], "only contact rows are counted");
        let lone = cut_passes(&CutTrace { contact: (0..14).map(|k| k == 7).collect(), ..two_passes() });
        assert!(lone.events.is_empty() && lone.first_to_last_s.is_none() && lone.rows_forward_still_back == [0; 3], "{lone:?}");
        c[8] = true; // now two rows (6, 7) apart: one pass
        let p = cut_passes(&CutTrace { contact: c, ..two_passes() });
        assert_eq!(p.events, vec![(3, 11)]);
        assert!(p.gaps_s.is_empty());
        assert_eq!(p.rows_forward_still_back, [2, 0, 4]);
    }

    #[test]
    fn a_cut_without_contact_has_no_events_and_a_still_blade_no_direction() {
        let none = cut_passes(&CutTrace { contact: vec![false; 14], ..two_passes() });
        assert!(none.events.is_empty() && none.first_to_last_s.is_none());
        let still = CutTrace { blade_xy_m: vec![[0.0, 0.0]; 14], ..two_passes() };
        let p = cut_passes(&still);
        assert_eq!(p.events.len(), 2);
        assert_eq!(p.rows_forward_still_back, [0, 0, 0], "no feed direction, no motion statistics");
        assert_eq!(stats(&[p]).unwrap().back_share, None);
        assert!(stats(&[]).is_none());
    }
}
