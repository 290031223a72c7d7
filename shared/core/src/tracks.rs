//! Vehicle tracks: where each AUV is and what it is doing, as data.
//!
//! An AUV federate emits one [`TrackPoint`] at every event that changes its
//! position, its physical activity or who commands it (the plan, a replan
//! policy, the planner's orders), and one at every failing rationale. Points
//! travel with the trace (only traced episodes have tracks) through both
//! transports, are merged in the trace's causal order and written as
//! `tracks.csv` by the launcher. They never enter `trace.jsonl`, so the trace
//! hash is unchanged by them.
//!
//! **Positions between points.** A point holds the position at its instant.
//! While the activity of a point is `diving` or `transit`, the vehicle moves
//! in a straight line at constant speed to the position of the vehicle's next
//! point (the leg's end, or where a crash stopped it); otherwise it stays
//! where its point puts it until the next one. A surfacing AUV is displaced
//! by the ocean at one instant: `surfacing` at the leg's target, then
//! `surfaced` at the displaced position (`dx`, `dy`).

use crate::plan::{Action, Partners};
use crate::policy::PolicyKind;
use crate::scenario::Scenario;
use crate::time::us_to_secs;
use serde::{Deserialize, Serialize};

/// What happened at a track point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackEvent {
    /// The episode begins at the start position.
    Start,
    /// A YOYO leg begins (submerged, towards `to`).
    Dive,
    /// A GOTO leg begins (on the surface, towards `to`).
    Transit,
    /// The YOYO leg ends under water at its target; the ocean acts next.
    Surfacing,
    /// Surfaced, displaced by the ocean (`dx`, `dy`).
    Surfaced,
    /// A GOTO leg ended at its target.
    Arrived,
    /// A CONNECT starts listening for `partner` until `until`.
    Listen,
    /// A wifi link with `partner` formed; the CONNECT completes after c_w.
    Linked,
    /// The CONNECT with `partner` completed.
    Connected,
    /// A listen ended without a link.
    ListenExpired,
    /// A rationale failed (its target P in `to`, its partner in `partner`).
    RationaleFailed,
    /// A replan policy starts (`mode`).
    Policy,
    /// A satellite session opens.
    Satellite,
    /// The satellite session ended with the planner's reply.
    SessionEnd,
    /// The vehicle follows the planner's orders from here.
    Orders,
    /// Holding surfaced and stopped until `until` (the planner's proceed-at).
    Hold,
    /// A hold ended.
    Released,
    /// The failing rationale holds again; the plan resumes.
    Recovered,
    /// END: this vehicle is done.
    End,
    /// A fresh mission computer (fault plan `restart`) resumes the plan
    /// where the planner's log puts the vehicle. What the crashed one held
    /// died with it, as its trace did: a restarted vehicle's points of the
    /// episode begin here.
    Rejoined,
    /// The vehicle is lost (fault plan `kill`). Its own points of the episode
    /// died with its process; this one is written for it by the launcher, at
    /// its last known position (`loss.rs`).
    Lost,
}

impl TrackEvent {
    /// The name `tracks.csv` writes.
    pub fn name(self) -> &'static str {
        match self {
            TrackEvent::Start => "start",
            TrackEvent::Dive => "dive",
            TrackEvent::Transit => "transit",
            TrackEvent::Surfacing => "surfacing",
            TrackEvent::Surfaced => "surfaced",
            TrackEvent::Arrived => "arrived",
            TrackEvent::Listen => "listen",
            TrackEvent::Linked => "linked",
            TrackEvent::Connected => "connected",
            TrackEvent::ListenExpired => "listen_expired",
            TrackEvent::RationaleFailed => "rationale_failed",
            TrackEvent::Policy => "policy",
            TrackEvent::Satellite => "satellite",
            TrackEvent::SessionEnd => "session_end",
            TrackEvent::Orders => "orders",
            TrackEvent::Hold => "hold",
            TrackEvent::Released => "released",
            TrackEvent::Recovered => "recovered",
            TrackEvent::End => "end",
            TrackEvent::Rejoined => "rejoined",
            TrackEvent::Lost => "lost",
        }
    }

    /// Every event, in declaration order.
    pub const ALL: [TrackEvent; 21] = [
        TrackEvent::Start,
        TrackEvent::Dive,
        TrackEvent::Transit,
        TrackEvent::Surfacing,
        TrackEvent::Surfaced,
        TrackEvent::Arrived,
        TrackEvent::Listen,
        TrackEvent::Linked,
        TrackEvent::Connected,
        TrackEvent::ListenExpired,
        TrackEvent::RationaleFailed,
        TrackEvent::Policy,
        TrackEvent::Satellite,
        TrackEvent::SessionEnd,
        TrackEvent::Orders,
        TrackEvent::Hold,
        TrackEvent::Released,
        TrackEvent::Recovered,
        TrackEvent::End,
        TrackEvent::Rejoined,
        TrackEvent::Lost,
    ];

    /// The event named `s` (as [`TrackEvent::name`] writes it).
    pub(crate) fn parse(s: &str) -> Option<TrackEvent> {
        TrackEvent::ALL.into_iter().find(|e| e.name() == s)
    }
}

/// What the vehicle physically does from a point on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackActivity {
    /// Surfaced and stopped, not listening.
    Surfaced,
    /// Submerged on a YOYO leg.
    Diving,
    /// On the surface on a GOTO leg.
    Transit,
    /// At the end of a YOYO leg, waiting for the ocean (one instant).
    Surfacing,
    /// Surfaced, stopped, listening on wifi.
    Listening,
    /// Linked, completing the CONNECT (c_w).
    Linked,
    /// In a satellite session.
    Satellite,
    /// Holding at the planner's order.
    Holding,
    /// At END, or lost: the vehicle does nothing more.
    Done,
}

impl TrackActivity {
    /// The name `tracks.csv` writes.
    pub fn name(self) -> &'static str {
        match self {
            TrackActivity::Surfaced => "surfaced",
            TrackActivity::Diving => "diving",
            TrackActivity::Transit => "transit",
            TrackActivity::Surfacing => "surfacing",
            TrackActivity::Listening => "listening",
            TrackActivity::Linked => "linked",
            TrackActivity::Satellite => "satellite",
            TrackActivity::Holding => "holding",
            TrackActivity::Done => "done",
        }
    }

    /// Every activity, in declaration order.
    pub const ALL: [TrackActivity; 9] = [
        TrackActivity::Surfaced,
        TrackActivity::Diving,
        TrackActivity::Transit,
        TrackActivity::Surfacing,
        TrackActivity::Listening,
        TrackActivity::Linked,
        TrackActivity::Satellite,
        TrackActivity::Holding,
        TrackActivity::Done,
    ];

    /// The activity named `s` (as [`TrackActivity::name`] writes it).
    pub(crate) fn parse(s: &str) -> Option<TrackActivity> {
        TrackActivity::ALL.into_iter().find(|a| a.name() == s)
    }

    /// Whether the vehicle moves during this activity (positions in between
    /// are interpolated, see the module docs).
    pub fn moves(self) -> bool {
        matches!(self, TrackActivity::Diving | TrackActivity::Transit)
    }
}

/// Who commands the vehicle from a point on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The team plan.
    Plan,
    /// A replan policy of Algorithm 1.
    Policy(PolicyKind),
    /// The planner's orders (or a pending satellite reply).
    Planner,
}

impl Mode {
    /// The name `tracks.csv` writes: `plan`, `planner`, or the policy's name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Plan => "plan",
            Mode::Policy(k) => k.name(),
            Mode::Planner => "planner",
        }
    }

    /// The mode named `s` (as [`Mode::name`] writes it).
    pub(crate) fn parse(s: &str) -> Option<Mode> {
        match s {
            "plan" => Some(Mode::Plan),
            "planner" => Some(Mode::Planner),
            other => PolicyKind::parse(other).map(Mode::Policy),
        }
    }
}

/// What a vehicle reports at a track point (the federate fills this in).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// The vehicle's AUV id, 1-based.
    pub auv: u16,
    /// What happened at this point.
    pub event: TrackEvent,
    /// What the vehicle does from here on.
    pub activity: TrackActivity,
    /// Who commands it from here on.
    pub mode: Mode,
    /// Position x, km.
    pub x: f64,
    /// Position y, km.
    pub y: f64,
    /// A move's destination, or a failing rationale's target P.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<[f64; 2]>,
    /// The ocean's displacement on surfacing, km.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displaced: Option<[f64; 2]>,
    /// Partner set of a listen, link or failing CANCONNECT.
    #[serde(default, skip_serializing_if = "Partners::is_empty")]
    pub partner: Partners,
    /// Until when a listen or a hold lasts, µs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until_us: Option<i64>,
}

impl Track {
    /// A point with only the required fields.
    pub fn at(auv: u16, event: TrackEvent, activity: TrackActivity, mode: Mode, pos: glam::DVec2) -> Track {
        Track {
            auv,
            event,
            activity,
            mode,
            x: pos.x,
            y: pos.y,
            to: None,
            displaced: None,
            partner: Partners::NONE,
            until_us: None,
        }
    }
}

/// One row of `tracks.csv`: a [`Track`] at an instant of an episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    /// The campaign cell.
    pub cell: u32,
    /// The episode within the cell.
    pub episode: u32,
    /// Simulated time, µs.
    pub t_us: i64,
    /// The microstep of the instant.
    pub micro: u32,
    /// Order of the vehicle's points within an instant.
    pub seq: u32,
    /// What the vehicle reports.
    pub track: Track,
}

impl TrackPoint {
    /// The trace's merge order (vehicles in id order).
    pub fn order_key(&self) -> (u32, u32, i64, u32, u16, u32) {
        (self.cell, self.episode, self.t_us, self.micro, self.track.auv, self.seq)
    }

    /// The partner set of the point (empty if none).
    pub fn partners(&self) -> Partners {
        self.track.partner
    }
}

/// Sorts points from all vehicles into the trace's causal order.
pub fn merge_tracks(points: &mut [TrackPoint]) {
    points.sort_by_key(|p| p.order_key());
}

/// The columns of `tracks.csv`.
pub const CSV_COLUMNS: [&str; 17] = [
    "cell", "episode", "vehicle", "t_s", "t_us", "micro", "event", "activity", "mode", "x_km", "y_km", "to_x_km",
    "to_y_km", "dx_km", "dy_km", "partner", "until_s",
];

/// `tracks.csv` as bytes, from merged points.
pub fn tracks_csv(points: &[TrackPoint]) -> Vec<u8> {
    let mut out = Vec::with_capacity(points.len() * 96 + 160);
    write_csv(points, &mut out).expect("in memory");
    out
}

/// Streams `tracks.csv` (header included) to `w`.
pub fn write_csv(points: &[TrackPoint], mut w: impl std::io::Write) -> std::io::Result<()> {
    writeln!(w, "{}", CSV_COLUMNS.join(","))?;
    let opt = |v: Option<f64>| v.map(|v| format!("{v:.9}")).unwrap_or_default();
    for p in points {
        let t = &p.track;
        writeln!(
            w,
            "{},{},{},{:.6},{},{},{},{},{},{:.9},{:.9},{},{},{},{},{},{}",
            p.cell,
            p.episode,
            t.auv,
            us_to_secs(p.t_us),
            p.t_us,
            p.micro,
            t.event.name(),
            t.activity.name(),
            t.mode.name(),
            t.x,
            t.y,
            opt(t.to.map(|v| v[0])),
            opt(t.to.map(|v| v[1])),
            opt(t.displaced.map(|v| v[0])),
            opt(t.displaced.map(|v| v[1])),
            p.partners(),
            t.until_us.map(|u| format!("{:.6}", us_to_secs(u))).unwrap_or_default(),
        )?;
    }
    Ok(())
}

/// Reads the points of one episode of a cell back from `tracks.csv` (at the
/// file's precision: 1e-9 km, 1 µs), in file order.
pub fn read_csv_episode(text: &str, cell: u32, episode: u32) -> Result<Vec<TrackPoint>, TracksCsvError> {
    let mut lines = text.lines();
    let header = lines.next().ok_or(TracksCsvError::Empty)?;
    if header != CSV_COLUMNS.join(",") {
        return Err(TracksCsvError::Header);
    }
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        let bad = |error: RowError| TracksCsvError::Line { line: k + 2, error };
        // Cheap filter before parsing the whole row.
        let mut it = line.splitn(3, ',');
        let (c, e) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
        if c.parse::<u32>().map_err(|_| bad(RowError::Key("cell")))? != cell
            || e.parse::<u32>().map_err(|_| bad(RowError::Key("episode")))? != episode
        {
            continue;
        }
        out.push(parse_row(line).map_err(bad)?);
    }
    Ok(out)
}

/// A `tracks.csv` that [`read_csv_episode`] could not read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TracksCsvError {
    /// Not even a header.
    #[error("empty file")]
    Empty,
    /// The header is not [`CSV_COLUMNS`]: another file, or another version's.
    #[error("not a tracks.csv (unexpected header)")]
    Header,
    /// A row of the episode asked for that does not parse.
    #[error("line {line}: {error}")]
    Line {
        /// Its line number in the file, 1-based (the header is line 1).
        line: usize,
        /// What is wrong with it.
        error: RowError,
    },
}

/// What is wrong with one row of `tracks.csv`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RowError {
    /// The `cell` or `episode` column (read before the rest) is not a number.
    #[error("{0}")]
    Key(&'static str),
    /// The row has the wrong number of fields.
    #[error("{found} fields, expected {expected}")]
    Fields {
        /// How many it has.
        found: usize,
        /// How many [`CSV_COLUMNS`] has.
        expected: usize,
    },
    /// A field that does not parse as its column's type or name.
    #[error("{column}: `{value}`")]
    Value {
        /// The column (`partner` for the partners list).
        column: &'static str,
        /// The field as written.
        value: String,
    },
}

/// The (cell, episode) pairs present in `tracks.csv`, in file order.
pub fn csv_episodes(text: &str) -> Vec<(u32, u32)> {
    let mut out: Vec<(u32, u32)> = Vec::new();
    for line in text.lines().skip(1) {
        let mut it = line.splitn(3, ',');
        if let (Some(Ok(c)), Some(Ok(e))) = (it.next().map(str::parse), it.next().map(str::parse)) {
            if out.last() != Some(&(c, e)) {
                out.push((c, e));
            }
        }
    }
    out
}

fn parse_row(line: &str) -> Result<TrackPoint, RowError> {
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != CSV_COLUMNS.len() {
        return Err(RowError::Fields { found: f.len(), expected: CSV_COLUMNS.len() });
    }
    let field = |column: &'static str, i: usize| RowError::Value { column, value: f[i].to_string() };
    let num = |i: usize| f[i].parse::<f64>().map_err(|_| field(CSV_COLUMNS[i], i));
    let opt = |i: usize| if f[i].is_empty() { Ok(None) } else { num(i).map(Some) };
    let int = |i: usize| f[i].parse::<i64>().map_err(|_| field(CSV_COLUMNS[i], i));
    let pair = |a: Option<f64>, b: Option<f64>| a.zip(b).map(|(a, b)| [a, b]);
    let partner = f[15]
        .split_whitespace()
        .map(|a| a.parse::<u16>().map_err(|_| field("partner", 15)))
        .collect::<Result<Vec<u16>, RowError>>()?;
    Ok(TrackPoint {
        cell: int(0)? as u32,
        episode: int(1)? as u32,
        t_us: int(4)?,
        micro: int(5)? as u32,
        seq: 0,
        track: Track {
            auv: int(2)? as u16,
            event: TrackEvent::parse(f[6]).ok_or_else(|| field("event", 6))?,
            activity: TrackActivity::parse(f[7]).ok_or_else(|| field("activity", 7))?,
            mode: Mode::parse(f[8]).ok_or_else(|| field("mode", 8))?,
            x: num(9)?,
            y: num(10)?,
            to: pair(opt(11)?, opt(12)?),
            displaced: pair(opt(13)?, opt(14)?),
            partner: Partners::of(partner),
            until_us: opt(16)?.map(|s| (s * 1e6).round() as i64),
        },
    })
}

/// Where vehicle `auv` is at `t_us`, from its points of one episode in order
/// (the rule of the module docs); `None` before its first point.
pub fn position_at(points: &[TrackPoint], auv: u16, t_us: i64) -> Option<(f64, f64)> {
    let mine: Vec<&TrackPoint> = points.iter().filter(|p| p.track.auv == auv).collect();
    position_in(&mine, t_us)
}

/// Where a vehicle is at `t_us`, from its own points of one episode in time
/// order (owned or borrowed), by bisection: the one copy of the rule, for a
/// caller that asks many times of one vehicle (the mission map) at log n
/// each. `None` before its first point.
pub fn position_in<P: std::borrow::Borrow<TrackPoint>>(mine: &[P], t_us: i64) -> Option<(f64, f64)> {
    let k = mine.partition_point(|p| p.borrow().t_us <= t_us).checked_sub(1)?;
    let p = mine[k].borrow();
    match mine.get(k + 1).map(|n| n.borrow()) {
        Some(next) if p.track.activity.moves() && next.t_us > p.t_us => {
            let f = (t_us - p.t_us) as f64 / (next.t_us - p.t_us) as f64;
            Some((p.track.x + (next.track.x - p.track.x) * f, p.track.y + (next.track.y - p.track.y) * f))
        }
        _ => Some((p.track.x, p.track.y)),
    }
}

/// A planned path's corner: (x, y, whether the leg to it is a YOYO).
pub type Waypoint = (f64, f64, bool);

/// The plan as drawn on a map: per vehicle, its start and the targets of its
/// moves in plan order (`true`: a YOYO leg), and the rendezvous points.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PlannedMission {
    /// (vehicle, waypoints), vehicles in id order.
    pub paths: Vec<(u16, Vec<Waypoint>)>,
    /// (rendezvous id, members, location).
    pub rendezvous: Vec<(u32, Vec<u16>, (f64, f64))>,
    /// The wifi range R, km.
    pub wifi_range_km: f64,
}

impl PlannedMission {
    /// The planned mission of a scenario's team plan.
    pub fn of(s: &Scenario) -> PlannedMission {
        let mut paths = Vec::new();
        for auv in 1..=s.n_auvs() as u16 {
            let start = s.starts[auv as usize - 1];
            let mut pts = vec![(start.x, start.y, false)];
            for step in s.plan.steps(auv) {
                match step.action {
                    Action::Goto(p) => pts.push((p.x, p.y, false)),
                    Action::Yoyo(p) => pts.push((p.x, p.y, true)),
                    _ => {}
                }
            }
            paths.push((auv, pts));
        }
        let mut rendezvous = Vec::new();
        for rv in &s.plan.rendezvous {
            // One point per rendezvous: the first member's P (they coincide in Table I).
            if let Some(p) = rv.location.iter().flatten().next() {
                rendezvous.push((rv.id, rv.members.clone(), (p.x, p.y)));
            } else {
                // A CONNECT without a preceding move: where that member is when it starts it.
                let auv = rv.members[0];
                let step = rv.steps[0];
                let pos = s.plan.steps(auv)[..step]
                    .iter()
                    .rev()
                    .find_map(|st| match st.action {
                        Action::Goto(p) | Action::Yoyo(p) => Some(p),
                        _ => None,
                    })
                    .unwrap_or(s.starts[auv as usize - 1]);
                rendezvous.push((rv.id, rv.members.clone(), (pos.x, pos.y)));
            }
        }
        PlannedMission { paths, rendezvous, wifi_range_km: s.params.wifi_range }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn point(t_us: i64, auv: u16, event: TrackEvent, activity: TrackActivity, x: f64, y: f64) -> TrackPoint {
        TrackPoint {
            cell: 0,
            episode: 3,
            t_us,
            micro: 0,
            seq: 0,
            track: Track::at(auv, event, activity, Mode::Plan, DVec2::new(x, y)),
        }
    }

    #[test]
    fn csv_round_trips_at_its_precision() {
        let mut a = point(1_500_000, 2, TrackEvent::Surfaced, TrackActivity::Surfaced, 7.998733020123, 4.0322441);
        a.track.displaced = Some([-0.001266979877, 0.0322441]);
        a.track.mode = Mode::Policy(PolicyKind::StarGoto);
        let mut b = point(2_000_001, 1, TrackEvent::Listen, TrackActivity::Listening, 1.0, 3.0);
        b.track.partner = Partners::of([2, 3]);
        b.track.until_us = Some(302_000_001);
        b.track.to = Some([8.0, 4.0]);
        let mut pts = vec![b, a];
        merge_tracks(&mut pts);
        assert_eq!(pts[0].track.auv, 2, "merged by time first");
        let text = String::from_utf8(tracks_csv(&pts)).unwrap();
        assert!(
            text.contains(",listen,listening,plan,1.000000000,3.000000000,8.000000000,4.000000000,,,2 3,302.000001\n")
        );
        let back = read_csv_episode(&text, 0, 3).unwrap();
        assert_eq!(back.len(), 2);
        for (p, q) in pts.iter().zip(&back) {
            assert_eq!(
                (p.t_us, p.micro, p.track.auv, p.track.event, p.track.activity),
                (q.t_us, q.micro, q.track.auv, q.track.event, q.track.activity)
            );
            assert_eq!(
                (p.track.mode, p.track.partner, p.track.until_us),
                (q.track.mode, q.track.partner, q.track.until_us)
            );
            assert!((p.track.x - q.track.x).abs() < 1e-9 && (p.track.y - q.track.y).abs() < 1e-9);
        }
        assert_eq!(back[0].track.displaced.map(|d| (d[0] * 1e9).round()), Some(-1266980.0));
        assert!(read_csv_episode(&text, 0, 4).unwrap().is_empty());
        assert_eq!(csv_episodes(&text), vec![(0, 3)]);
        assert!(read_csv_episode("a,b\n", 0, 0).is_err());
    }

    #[test]
    fn positions_between_points() {
        let pts = vec![
            point(0, 1, TrackEvent::Start, TrackActivity::Surfaced, 1.0, 3.0),
            point(10, 1, TrackEvent::Dive, TrackActivity::Diving, 1.0, 3.0),
            point(110, 1, TrackEvent::Surfacing, TrackActivity::Surfacing, 8.0, 4.0),
            point(110, 1, TrackEvent::Surfaced, TrackActivity::Surfaced, 8.1, 4.0),
        ];
        assert_eq!(position_at(&pts, 1, -1), None);
        assert_eq!(position_at(&pts, 2, 50), None);
        assert_eq!(position_at(&pts, 1, 5), Some((1.0, 3.0)));
        let (x, y) = position_at(&pts, 1, 60).unwrap();
        assert!((x - 4.5).abs() < 1e-12 && (y - 3.5).abs() < 1e-12);
        // At the surfacing instant the ocean's displacement has acted.
        assert_eq!(position_at(&pts, 1, 110), Some((8.1, 4.0)));
        assert_eq!(position_at(&pts, 1, 10_000), Some((8.1, 4.0)));
    }

    #[test]
    fn names_parse_back() {
        for e in TrackEvent::ALL {
            assert_eq!(TrackEvent::parse(e.name()), Some(e));
        }
        for a in TrackActivity::ALL {
            assert_eq!(TrackActivity::parse(a.name()), Some(a));
        }
        for m in [Mode::Plan, Mode::Planner, Mode::Policy(PolicyKind::GotoSatellite)] {
            assert_eq!(Mode::parse(m.name()), Some(m));
        }
    }

    #[test]
    fn planned_mission_of_table_one() {
        let s = Scenario::default_mission();
        let plan = PlannedMission::of(&s);
        assert_eq!(plan.paths.len(), 2);
        let (auv, pts) = &plan.paths[0];
        assert_eq!(*auv, 1);
        assert_eq!(pts.len(), 7, "the start and six YOYO targets");
        assert_eq!(pts[1], (8.0, 4.0, true));
        assert_eq!(plan.rendezvous.len(), 7);
        assert_eq!(plan.rendezvous[0].2, (1.0, 3.0), "the first CONNECT is at the start");
        assert_eq!(plan.rendezvous[1].2, (8.0, 4.0));
        assert_eq!(plan.wifi_range_km, 0.1);
    }
}

#[cfg(test)]
mod size {
    /// Every traced episode's points are held until `tracks.csv` is written
    /// (about 100 per Table I episode): keep them small. (128 bytes while
    /// a partner set was one `u64`; a set for a team of 252 is 32 bytes.)
    #[test]
    fn a_track_point_stays_small() {
        let n = std::mem::size_of::<super::TrackPoint>();
        eprintln!("TrackPoint: {n} bytes");
        assert!(n <= 144, "{n} bytes");
    }
}
