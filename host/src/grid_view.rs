//! Text and JSON views of grid worlds: layouts, value tables and policy arrow grids.

use tinyrl::env::{Action, Cell, CellKind, GridWorld};
use tinyrl::model::ActionSet;

/// What a cell shows: the entry of its state index, or, for a wall, the cliff, the goal or
/// a cell that is no state, its map glyph (`#`, `C`, `G` …).
fn shown(world: &GridWorld, cell: Cell, entry: &impl Fn(Cell, usize) -> String) -> String {
    match (world.kind(cell), world.index_of(cell)) {
        (Some(CellKind::Wall | CellKind::Cliff | CellKind::Goal), _) | (_, None) => {
            world.glyph(cell).unwrap_or('?').to_string()
        }
        (_, Some(index)) => entry(cell, index),
    }
}

/// A table with one right-aligned entry per cell; `entry` gives the text of state cells,
/// and walls, cliffs and the goal show their glyph.
pub(crate) fn cell_table(world: &GridWorld, entry: impl Fn(Cell, usize) -> String) -> String {
    let rows: Vec<Vec<String>> = (0..world.rows())
        .map(|r| {
            (0..world.cols())
                .map(|c| shown(world, Cell::new(r, c), &entry))
                .collect()
        })
        .collect();
    let width = rows
        .iter()
        .flatten()
        .map(|s| s.chars().count())
        .max()
        .unwrap_or(1);
    rows.iter()
        .map(|row| {
            row.iter()
                .map(|s| format!("{s:>width$}"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The layout as a map, one glyph per cell.
pub(crate) fn layout(world: &GridWorld) -> String {
    world.to_string()
}

/// A value table with `decimals` decimals.
pub(crate) fn value_table(world: &GridWorld, values: &[f64], decimals: usize) -> String {
    cell_table(world, |_, index| format!("{:.decimals$}", values[index]))
}

/// Arrows for an action set, e.g. `↑→` for a tie.
pub(crate) fn arrows(set: ActionSet) -> String {
    set.iter()
        .filter_map(Action::from_index)
        .map(Action::arrow)
        .collect()
}

/// An arrow grid: `actions(index)` gives the set of actions drawn in each state.
pub(crate) fn arrow_grid(world: &GridWorld, actions: impl Fn(usize) -> ActionSet) -> String {
    cell_table(world, |_, index| arrows(actions(index)))
}

/// Text blocks placed side by side under their titles.
pub(crate) fn side_by_side(blocks: &[(&str, &str)]) -> String {
    let columns: Vec<Vec<&str>> = blocks
        .iter()
        .map(|(title, body)| std::iter::once(*title).chain(body.lines()).collect())
        .collect();
    let widths: Vec<usize> = columns
        .iter()
        .map(|c| c.iter().map(|l| l.chars().count()).max().unwrap_or(0))
        .collect();
    let height = columns.iter().map(Vec::len).max().unwrap_or(0);
    (0..height)
        .map(|i| {
            let line: Vec<String> = columns
                .iter()
                .zip(&widths)
                .map(|(c, &w)| format!("{:<w$}", c.get(i).copied().unwrap_or("")))
                .collect();
            line.join("    ").trim_end().to_string()
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A rows × cols array for JSON: `entry(index)` for state cells, `None` (null) for walls and
/// cells that are not states.
pub(crate) fn json_rows<T>(
    world: &GridWorld,
    entry: impl Fn(usize) -> Option<T>,
) -> Vec<Vec<Option<T>>> {
    (0..world.rows())
        .map(|r| {
            (0..world.cols())
                .map(|c| world.index_of(Cell::new(r, c)).and_then(&entry))
                .collect()
        })
        .collect()
}

/// Action names of a set, for JSON.
pub(crate) fn action_names(set: ActionSet) -> Vec<&'static str> {
    set.iter()
        .filter_map(Action::from_index)
        .map(Action::name)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tinyrl::env::GRIDWORLD;

    #[test]
    fn arrow_grid_marks_walls_and_goal() {
        let grid = arrow_grid(&GRIDWORLD, |_| ActionSet(0b0011));
        let lines: Vec<&str> = grid.lines().collect();
        assert_eq!(lines.len(), 5);
        assert!(lines[2].contains('#') && lines[4].ends_with('G'));
        assert!(lines[0].starts_with("↑→"));
    }

    #[test]
    fn side_by_side_pads_columns() {
        let text = side_by_side(&[("a", "1\n22"), ("b", "3")]);
        assert_eq!(text, "a     b\n1     3\n22");
    }
}
