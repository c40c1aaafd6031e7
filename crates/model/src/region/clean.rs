//! Step 2 of the [module doc](super): **clean**. Every label keeps its largest 4-connected
//! component; smaller ones join the label they border most.

use std::collections::HashMap;

use super::raster::{rank, Components, Label, Raster};
use crate::ModelError;

/// Rounds of merging: a fragment merged into a label that itself loses can leave another
/// fragment, and a few rounds settle every raster met.
const CLEAN_ROUNDS: usize = 6;

/// Cleans the repaired raster (see the module doc), warned; no cavity left is an
/// [`ModelError::Impossible`] error.
pub(super) fn clean_fragments(
    r: &mut Raster,
    warnings: &mut Vec<String>,
) -> Result<(), ModelError> {
    let h = r.h;
    let area = |c: usize| c as f64 * h * h;
    let cleaned = r.clean();
    if cleaned > 0 {
        warnings.push(format!(
            "{:.4} mm² of detached fragments merged into their neighbours",
            area(cleaned)
        ));
    }
    if !r.lab.contains(&Label::Cavity) {
        return Err(ModelError::Impossible(
            "no cavity: nothing of globe_inner is left inside the wall; check globe_inner".into(),
        ));
    }
    Ok(())
}

impl Raster {
    /// Keeps the largest 4-connected component of every label; returns the cells changed.
    pub(super) fn clean(&mut self) -> usize {
        let mut total = 0;
        for _ in 0..CLEAN_ROUNDS {
            let n = self.lab.len();
            let Components {
                id: comp,
                sizes,
                labels: comp_label,
            } = self.all_components();
            // The largest component of each label (the first of equal size).
            let mut largest = [u32::MAX; 256];
            for (c, (&s, &l)) in sizes.iter().zip(&comp_label).enumerate() {
                let e = &mut largest[l as usize];
                if *e == u32::MAX || sizes[*e as usize] < s {
                    *e = c as u32;
                }
            }
            // Neighbour-label votes of the small components.
            let mut votes: HashMap<u32, HashMap<Label, usize>> = HashMap::new();
            for k in 0..n {
                let c = comp[k];
                if largest[self.lab[k] as usize] == c {
                    continue;
                }
                for q in self.neighbours(k) {
                    if comp[q] != c {
                        *votes.entry(c).or_default().entry(self.lab[q]).or_default() += 1;
                    }
                }
            }
            // The winning label of each outvoted component, looked up per cell by index.
            let mut winner: Vec<Option<Label>> = vec![None; sizes.len()];
            for (&c, v) in &votes {
                winner[c as usize] = v
                    .iter()
                    .max_by_key(|(l, n)| (**n, 255 - rank(**l)))
                    .map(|(&l, _)| l);
            }
            let mut changed = 0;
            for (k, &c) in comp.iter().enumerate() {
                if let Some(l) = winner[c as usize] {
                    self.lab[k] = l;
                    changed += 1;
                }
            }
            total += changed;
            if changed == 0 {
                break;
            }
        }
        total
    }
}
