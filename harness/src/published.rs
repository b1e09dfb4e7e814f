//! The paper's published numbers (`harness/published.ron`), shown beside
//! ours by `bench report`.

use serde::Deserialize;

/// One published row: a name and its formatted cells (Mean last).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Published {
    /// Method, e.g. "SAM (paper)".
    pub name: String,
    /// Cells as printed in the paper.
    pub cells: Vec<String>,
}

/// The three tables.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PublishedTables {
    /// NoCrash (12 cells + Mean).
    pub nocrash: Vec<Published>,
    /// Traffic-light (4 conditions + Mean).
    pub traffic_light: Vec<Published>,
    /// Traffic-school (12 cells + Mean).
    pub traffic_school: Vec<Published>,
    /// The supplementary material's CARLA benchmark (Table 6): CoRL2017 as
    /// the SAM repository runs it, Static / Dynamic per condition (8 cells
    /// + Mean), the `corl2017-sam` suite's columns.
    pub corl2017_sam: Vec<Published>,
}

/// Parses the file compiled into the binary.
pub fn tables() -> PublishedTables {
    ron::from_str(include_str!("../published.ron")).expect("published.ron is valid (tested)")
}

/// As (name, cells) pairs for [`crate::table::Table::markdown`].
pub fn rows(list: &[Published]) -> Vec<(String, Vec<String>)> {
    list.iter()
        .map(|p| (p.name.clone(), p.cells.clone()))
        .collect()
}

/// The cells `range` of each row (e.g. 6..12: NoCrash's new-town and
/// new-town/weather cells, the paper's Table 4) with their own Mean — the
/// mean of the cells' leading numbers, as the paper computes its
/// half-table means — for rows that have every one of those cells.
pub fn part(list: &[Published], range: std::ops::Range<usize>) -> Vec<(String, Vec<String>)> {
    let lead = |c: &str| c.split_whitespace().next()?.parse::<f64>().ok();
    list.iter()
        .filter_map(|p| {
            let cells: Vec<String> = p.cells.get(range.clone())?.to_vec();
            let values: Option<Vec<f64>> = cells.iter().map(|c| lead(c)).collect();
            let values = values?;
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            let mut row = cells;
            row.push(format!("{mean:.1}"));
            Some((p.name.clone(), row))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn published_tables_parse_with_their_column_counts() {
        let t = super::tables();
        assert!(t.nocrash.iter().all(|r| r.cells.len() == 13));
        assert!(t.traffic_school.iter().all(|r| r.cells.len() == 13));
        assert!(t.traffic_light.iter().all(|r| r.cells.len() == 5));
        assert!(t.corl2017_sam.iter().all(|r| r.cells.len() == 9));
        for list in [
            &t.nocrash,
            &t.traffic_school,
            &t.traffic_light,
            &t.corl2017_sam,
        ] {
            let names: std::collections::BTreeSet<_> = list.iter().map(|r| &r.name).collect();
            assert_eq!(names.len(), list.len(), "a row name repeats");
        }
    }

    #[test]
    fn cells_sit_in_the_suites_columns() {
        // Spot checks against the paper: Table 4 (new town, training
        // weather, Regular) and Table 1 (LBC, Training, Dense; its mean).
        let t = super::tables();
        let row = |name: &str| {
            t.nocrash
                .iter()
                .find(|r| r.name == name)
                .unwrap_or_else(|| panic!("no row {name}"))
        };
        assert_eq!(row("Multi-task (paper)").cells[7], "62 ± 2");
        assert_eq!(row("Multi-task (paper)").cells[12], "–");
        assert_eq!(row("LBC (paper)").cells[2], "95 ± 2");
        assert_eq!(row("LBC (paper)").cells[12], "96 ± 0.6");
        // Table 6: SAM, New town, Dynamic; CILRS's mean.
        let corl = |name: &str| {
            t.corl2017_sam
                .iter()
                .find(|r| r.name == name)
                .unwrap_or_else(|| panic!("no row {name}"))
        };
        assert_eq!(corl("SAM (paper)").cells[5], "92");
        assert_eq!(corl("CILRS (paper)").cells[8], "87");
    }

    #[test]
    fn half_tables_have_the_papers_means() {
        // Table 4 (new town): SAM 62.5, multi-task 55.7, SAM-NM 31.7; its
        // rows without new-town cells are left out.
        let t = super::tables();
        let rows = super::part(&t.nocrash, 6..12);
        let mean = |name: &str| {
            let r = rows.iter().find(|r| r.0 == name).unwrap();
            assert_eq!(r.1.len(), 7);
            r.1[6].clone()
        };
        assert_eq!(mean("SAM (paper)"), "62.5");
        assert_eq!(mean("Multi-task (paper)"), "55.7");
        assert_eq!(mean("SAM-NM (paper)"), "31.7");
        let training = super::part(&t.nocrash, 0..6);
        assert!(!training.iter().any(|r| r.0 == "LSD (paper)"));
    }
}
