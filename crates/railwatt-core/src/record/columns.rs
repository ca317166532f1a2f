//! The results tables, each declared once: a column's name, unit and meaning here are what
//! the recorder fills, the Python glue hands over, the Python tables are built from and the
//! docs list (`docs/results.md` is generated from [`schema`]).
//!
//! Adding a column: one line in a `columns!` block below (and, for a kernel column, the
//! value in the recorder's row, which the compiler asks for).

use serde::Serialize;

/// The values of one kernel column.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    F64(Vec<f64>),
    U32(Vec<u32>),
}

/// What a column holds, and where its values come from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ColumnKind {
    /// A measured or computed quantity (f64).
    Float,
    /// A whole number (u32 in the kernel, int64 in the table).
    Count,
    /// An index into one of the run's id lists (`ids`: `vehicle_ids`, `track_ids`, ...),
    /// turned into the ids where the table is made; the kernel column is `<name>_index`.
    Id { ids: &'static str },
    /// Not kept by the kernel: the sum of the named columns, computed where the table is
    /// made and placed after `after`.
    Sum { of: &'static [&'static str], after: &'static str },
}

/// One column of a results table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Column {
    /// Its name in the table (and in Parquet and CSV files).
    pub name: &'static str,
    /// Its unit (SI; empty for ids, counts and ratios).
    pub unit: &'static str,
    pub meaning: &'static str,
    #[serde(flatten)]
    pub kind: ColumnKind,
}

/// Declares a table's kernel columns once: the column vectors, the row the recorder
/// pushes, and the schema entries.
macro_rules! columns {
    (
        $(#[$doc:meta])* $table:ident, $row:ident, $schema:ident {
            $( $field:ident : $ty:ident as $kind:expr, $unit:literal, $meaning:literal; )*
        }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Default, Clone)]
        pub struct $table {
            $( pub $field: Vec<$ty>, )*
        }

        /// One row of the table, as the recorder pushes it.
        #[derive(Debug, Default, Clone, Copy)]
        pub struct $row {
            $( pub $field: $ty, )*
        }

        impl $table {
            /// Rows recorded.
            pub fn len(&self) -> usize {
                [$( self.$field.len() ),*][0]
            }

            pub fn is_empty(&self) -> bool {
                self.len() == 0
            }

            /// Room for `extra` more rows in every column, when the memory can be had: a
            /// reservation is an optimisation, so a refused one leaves the columns to grow
            /// as they fill (never an abort).
            pub fn reserve(&mut self, extra: usize) {
                $( let _ = self.$field.try_reserve(extra); )*
            }

            /// Bytes the columns hold (allocated capacity).
            pub fn allocated_bytes(&self) -> usize {
                0 $( + self.$field.capacity() * std::mem::size_of::<$ty>() )*
            }

            /// The kernel columns by name, in table order.
            pub fn into_columns(self) -> Vec<(&'static str, ColumnData)> {
                vec![ $( (stringify!($field), columns!(@data $ty, self.$field)), )* ]
            }

            /// The kernel columns by name, borrowed, in table order.
            pub fn columns(&self) -> Vec<(&'static str, ColumnRef<'_>)> {
                vec![ $( (stringify!($field), columns!(@ref $ty, self.$field)), )* ]
            }
        }

        impl Rows for $table {
            type Row = $row;

            #[inline]
            fn extend_rows(&mut self, rows: &[$row]) {
                $( self.$field.extend(rows.iter().map(|r| r.$field)); )*
            }

            fn len(&self) -> usize {
                $table::len(self)
            }

            fn reserve(&mut self, extra: usize) {
                $table::reserve(self, extra)
            }
        }

        /// The kernel columns of the table (see [`Column`]).
        pub const $schema: &[Column] = &[
            $( Column { name: columns!(@name $field, $kind), unit: $unit, meaning: $meaning, kind: $kind }, )*
        ];
    };
    (@data f64, $v:expr) => { ColumnData::F64($v) };
    (@data u32, $v:expr) => { ColumnData::U32($v) };
    (@ref f64, $v:expr) => { ColumnRef::F64(&$v) };
    (@ref u32, $v:expr) => { ColumnRef::U32(&$v) };
    // An id column's kernel field is `<name>_index`; the table calls it `<name>`.
    (@name $field:ident, $kind:expr) => { strip_index(stringify!($field)) };
}

/// A table of columns that takes rows: what [`Staged`] fills.
pub trait Rows: Default {
    type Row: Copy + Default + std::fmt::Debug;
    /// Appends `rows`, column by column.
    fn extend_rows(&mut self, rows: &[Self::Row]);
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Room for `extra` more rows, when the memory can be had.
    fn reserve(&mut self, extra: usize);
}

/// Rows held back before they go to the columns, a block at a time: 128 bytes of an f64
/// column and 64 of a u32 one, at least one whole cache line of each.
const STAGED_ROWS: usize = 16;

/// A table filled row by row, as the recorder fills its tables in the time loop: the rows
/// go to the columns a block at a time, one column after the other. Its table is had only
/// through [`Staged::finish`], which writes the rows still held.
///
/// Why blocks: a table's columns are allocations of one size, so each starts at the same
/// offset in its pages, and the values of one row, written one column after the other,
/// fall into the same cache set. With more columns than the cache has ways (the vehicles
/// table has 20), the lines being filled evict each other before they are full. A block
/// writes whole lines of one column in turn.
#[derive(Debug, Clone, Default)]
pub struct Staged<T: Rows> {
    table: T,
    block: [T::Row; STAGED_ROWS],
    held: usize,
}

impl<T: Rows> Staged<T> {
    #[inline]
    pub fn push(&mut self, row: T::Row) {
        self.block[self.held] = row;
        self.held += 1;
        if self.held == STAGED_ROWS {
            self.table.extend_rows(&self.block);
            self.held = 0;
        }
    }

    /// Rows pushed.
    pub fn len(&self) -> usize {
        self.table.len() + self.held
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Room for `extra` more rows in every column (see the tables' `reserve`).
    pub fn reserve(&mut self, extra: usize) {
        self.table.reserve(extra);
    }

    /// The table with every row pushed.
    pub fn finish(mut self) -> T {
        self.table.extend_rows(&self.block[..self.held]);
        self.table
    }
}

/// A borrowed kernel column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColumnRef<'a> {
    F64(&'a [f64]),
    U32(&'a [u32]),
}

/// `vehicle_index` -> `vehicle`: the table's name of an id column.
const fn strip_index(field: &'static str) -> &'static str {
    let bytes = field.as_bytes();
    let suffix = b"_index";
    if bytes.len() <= suffix.len() {
        return field;
    }
    let cut = bytes.len() - suffix.len();
    let mut k = 0;
    while k < suffix.len() {
        if bytes[cut + k] != suffix[k] {
            return field;
        }
        k += 1;
    }
    match std::str::from_utf8(bytes.split_at(cut).0) {
        Ok(name) => name,
        Err(_) => field,
    }
}

const FLOAT: ColumnKind = ColumnKind::Float;
const COUNT: ColumnKind = ColumnKind::Count;

columns! {
    /// Vehicle columns, one entry per recorded vehicle-step.
    VehicleColumns, VehicleRow, VEHICLE_KERNEL_COLUMNS {
        time_s: f64 as FLOAT, "s", "time at the end of the step";
        vehicle_index: u32 as ColumnKind::Id { ids: "vehicle_ids" }, "", "the vehicle (run) id";
        track_index: u32 as ColumnKind::Id { ids: "track_ids" }, "", "the track the vehicle is on";
        leg: u32 as COUNT, "", "index of the current track in the vehicle's path";
        s_m: f64 as FLOAT, "m", "position on that track (the track's own coordinate)";
        path_m: f64 as FLOAT, "m", "position of the head along the vehicle's whole path";
        speed_mps: f64 as FLOAT, "m/s", "speed at the end of the step";
        accel_mps2: f64 as FLOAT, "m/s2", "mean acceleration over the step";
        tractive_force_n: f64 as FLOAT, "N", "mean tractive force";
        electric_brake_force_n: f64 as FLOAT, "N", "mean electric brake force";
        friction_brake_force_n: f64 as FLOAT, "N", "mean friction brake force";
        mech_power_w: f64 as FLOAT, "W", "power through the motors: traction minus electric braking";
        elec_power_w: f64 as FLOAT, "W", "electrical demand at the pantograph before any network limit (> 0 drawn)";
        line_power_w: f64 as FLOAT, "W", "power exchanged with the line (> 0 drawn from it)";
        pantograph_voltage_v: f64 as FLOAT, "V", "pantograph voltage (0 where unsupplied)";
        line_current_a: f64 as FLOAT, "A", "current drawn from the line (> 0 drawn)";
        rail_potential_v: f64 as FLOAT, "V", "potential of the return under the vehicle against earth (against the reference rail where nothing connects the return to earth; 0 where unsupplied)";
        resistor_power_w: f64 as FLOAT, "W", "regenerated power burnt in the braking resistor";
        storage_power_w: f64 as FLOAT, "W", "on-board store's power at the DC link (> 0 delivered to the vehicle; 0 without a store)";
        soc: f64 as FLOAT, "", "on-board store's state of charge, 0 to 1 (0 without a store)";
    }
}

/// Vehicle columns computed where the table is made, not kept by the kernel.
pub const VEHICLE_DERIVED_COLUMNS: &[Column] = &[Column {
    name: "brake_force_n",
    unit: "N",
    meaning: "mean total brake force: electric plus friction",
    kind: ColumnKind::Sum { of: &["electric_brake_force_n", "friction_brake_force_n"], after: "tractive_force_n" },
}];

columns! {
    /// Substation columns, one entry per recorded substation-step.
    SubstationColumns, SubstationRow, SUBSTATION_KERNEL_COLUMNS {
        time_s: f64 as FLOAT, "s", "time at the end of the step";
        substation_index: u32 as ColumnKind::Id { ids: "substation_ids" }, "", "the substation id";
        busbar_voltage_v: f64 as FLOAT, "V", "positive busbar voltage";
        current_a: f64 as FLOAT, "A", "current into the line (> 0 feeding, < 0 taken back by a reversible substation)";
        power_w: f64 as FLOAT, "W", "power into the line (> 0 feeding)";
        rail_potential_v: f64 as FLOAT, "V", "potential of its return (negative busbar) against earth";
        earthing_current_a: f64 as FLOAT, "A", "current from its return into earth through its earthing (< 0 while a drainage diode conducts; 0 when floating)";
    }
}

columns! {
    /// Wayside storage columns, one entry per recorded store-step.
    StorageColumns, StorageRow, STORAGE_KERNEL_COLUMNS {
        time_s: f64 as FLOAT, "s", "time at the end of the step";
        storage_index: u32 as ColumnKind::Id { ids: "storage_ids" }, "", "the wayside store id";
        voltage_v: f64 as FLOAT, "V", "line voltage at the store";
        power_w: f64 as FLOAT, "W", "power delivered into the line (> 0 discharging, < 0 charging)";
        soc: f64 as FLOAT, "", "state of charge, 0 to 1";
    }
}

columns! {
    /// Trailing-window columns, one entry per evaluated element (substation, conductor
    /// section or link) and window, sampled at recorded steps every tenth of the window's
    /// length, once the window is full.
    WindowColumns, WindowRow, WINDOW_KERNEL_COLUMNS {
        time_s: f64 as FLOAT, "s", "time at the end of the step (the end of the window)";
        element_index: u32 as ColumnKind::Id { ids: "window_element_ids" }, "", "the substation, conductor section (TRACK:FROM_M-TO_M) or link id";
        conductor: u32 as COUNT, "", "1 for a conductor section or link, 0 for a substation";
        window_s: f64 as FLOAT, "s", "the window's length";
        mean_current_a: f64 as FLOAT, "A", "mean current over the window (a substation's rectifier current, a conductor's contact current)";
        rms_current_a: f64 as FLOAT, "A", "root mean square of that current over the window";
        mean_power_w: f64 as FLOAT, "W", "a substation's mean grid power over the window (0 for a conductor)";
    }
}
/// The timetable table's columns, one row per timetabled run and OCP (see
/// `record::timetable`); the times are null where the timetable has none or the run did
/// not get there.
pub const TIMETABLE_COLUMNS: &[Column] = &[
    Column {
        name: "train",
        unit: "",
        meaning: "the railML train id (the run id)",
        kind: ColumnKind::Id { ids: "vehicle_ids" },
    },
    Column { name: "ocp", unit: "", meaning: "the timetabled OCP id", kind: ColumnKind::Id { ids: "ocp_ids" } },
    Column { name: "scheduled_arrival_s", unit: "s", meaning: "scheduled arrival on the scenario clock", kind: FLOAT },
    Column {
        name: "scheduled_departure_s",
        unit: "s",
        meaning: "scheduled departure on the scenario clock",
        kind: FLOAT,
    },
    Column { name: "arrival_s", unit: "s", meaning: "simulated arrival (passing time at an OCP passed)", kind: FLOAT },
    Column {
        name: "departure_s",
        unit: "s",
        meaning: "simulated departure (passing time at an OCP passed)",
        kind: FLOAT,
    },
    Column { name: "delay_s", unit: "s", meaning: "arrival minus scheduled arrival (< 0 early)", kind: FLOAT },
];

columns! {
    /// The rail potential table, one row per position along a track (every
    /// `[supply.rail_potential] step_m` and at every node), only where a return is connected
    /// to earth (see `record::rail`): the extremes over the run.
    RailPotentialTable, RailPotentialRow, RAIL_POTENTIAL_COLUMNS {
        track_index: u32 as ColumnKind::Id { ids: "track_ids" }, "", "the track";
        s_m: f64 as FLOAT, "m", "position on the track (its own coordinate)";
        min_v: f64 as FLOAT, "V", "lowest rail potential there over the run (against earth)";
        max_v: f64 as FLOAT, "V", "highest rail potential there over the run (against earth)";
    }
}

columns! {
    /// The stray current table, one row per recorded step and track whose return leaks to
    /// earth (see `record::rail`).
    StrayCurrentColumns, StrayCurrentRow, STRAY_CURRENT_COLUMNS {
        time_s: f64 as FLOAT, "s", "time at the end of the step";
        track_index: u32 as ColumnKind::Id { ids: "track_ids" }, "", "the track";
        stray_current_a: f64 as FLOAT, "A", "current leaving the track's return into earth (the leakage integrated where the rails are above earth)";
    }
}

/// The columns of one table in table order: kernel columns with the derived ones placed
/// after the column each names.
pub fn table_columns(kernel: &[Column], derived: &[Column]) -> Vec<Column> {
    let mut out = Vec::with_capacity(kernel.len() + derived.len());
    for c in kernel {
        out.push(*c);
        out.extend(derived.iter().filter(|d| matches!(d.kind, ColumnKind::Sum { after, .. } if after == c.name)));
    }
    out
}

/// Every results table with its columns in table order.
#[derive(Debug, Clone, Serialize)]
pub struct Schema {
    pub vehicles: Vec<Column>,
    pub substations: Vec<Column>,
    pub storage: Vec<Column>,
    pub windows: Vec<Column>,
    pub timetable: Vec<Column>,
    pub rail_potential: Vec<Column>,
    pub stray_current: Vec<Column>,
}

/// The schema of the results tables.
pub fn schema() -> Schema {
    Schema {
        vehicles: table_columns(VEHICLE_KERNEL_COLUMNS, VEHICLE_DERIVED_COLUMNS),
        substations: table_columns(SUBSTATION_KERNEL_COLUMNS, &[]),
        storage: table_columns(STORAGE_KERNEL_COLUMNS, &[]),
        windows: table_columns(WINDOW_KERNEL_COLUMNS, &[]),
        timetable: TIMETABLE_COLUMNS.to_vec(),
        rail_potential: RAIL_POTENTIAL_COLUMNS.to_vec(),
        stray_current: STRAY_CURRENT_COLUMNS.to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_columns_drop_the_index_suffix() {
        assert_eq!(strip_index("vehicle_index"), "vehicle");
        assert_eq!(strip_index("leg"), "leg");
        assert_eq!(strip_index("_index"), "_index");
    }

    #[test]
    fn every_derived_column_follows_a_kernel_column_and_sums_kernel_columns() {
        let names: Vec<&str> = VEHICLE_KERNEL_COLUMNS.iter().map(|c| c.name).collect();
        for d in VEHICLE_DERIVED_COLUMNS {
            let ColumnKind::Sum { of, after } = d.kind else { panic!("{} is not derived", d.name) };
            assert!(names.contains(&after));
            assert!(of.iter().all(|c| names.contains(c)));
        }
        let table = schema().vehicles;
        assert_eq!(table.len(), VEHICLE_KERNEL_COLUMNS.len() + VEHICLE_DERIVED_COLUMNS.len());
        let at = table.iter().position(|c| c.name == "brake_force_n").expect("derived column listed");
        assert_eq!(table[at - 1].name, "tractive_force_n");
    }

    #[test]
    fn a_reservation_no_machine_can_make_is_skipped_not_an_abort() {
        let mut cols = VehicleColumns::default();
        cols.reserve(usize::MAX / 64);
        assert_eq!(cols.allocated_bytes(), 0);
        let mut rows = Staged { table: cols, ..Default::default() };
        rows.push(VehicleRow::default());
        assert_eq!(rows.finish().len(), 1);
    }

    #[test]
    fn staged_rows_reach_every_column_in_order_the_last_block_at_the_finish() {
        let mut rows: Staged<SubstationColumns> = Staged::default();
        let n = 3 * STAGED_ROWS + 5;
        for k in 0..n {
            assert_eq!(rows.len(), k);
            let x = k as f64;
            rows.push(SubstationRow {
                time_s: x,
                substation_index: k as u32,
                busbar_voltage_v: 2.0 * x,
                current_a: 3.0 * x,
                power_w: 4.0 * x,
                rail_potential_v: 5.0 * x,
                earthing_current_a: 6.0 * x,
            });
        }
        let table = rows.finish();
        assert_eq!(table.len(), n);
        let expect = |scale: f64| (0..n).map(|k| scale * k as f64).collect::<Vec<f64>>();
        assert_eq!(table.time_s, expect(1.0));
        assert_eq!(table.substation_index, (0..n as u32).collect::<Vec<u32>>());
        assert_eq!(table.busbar_voltage_v, expect(2.0));
        assert_eq!(table.current_a, expect(3.0));
        assert_eq!(table.power_w, expect(4.0));
        assert_eq!(table.rail_potential_v, expect(5.0));
        assert_eq!(table.earthing_current_a, expect(6.0));
    }

    #[test]
    fn the_columns_of_a_table_are_its_schema() {
        let cols = VehicleColumns::default().into_columns();
        let kernel: Vec<String> = VEHICLE_KERNEL_COLUMNS
            .iter()
            .map(|c| match c.kind {
                ColumnKind::Id { .. } => format!("{}_index", c.name),
                _ => c.name.to_string(),
            })
            .collect();
        let names: Vec<String> = cols.iter().map(|(n, _)| n.to_string()).collect();
        assert_eq!(names, kernel);
    }
}
