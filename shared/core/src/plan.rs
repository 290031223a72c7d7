//! The team plan: actions with rationales, its text format, and its rendezvous.
//!
//! Text format (one AUV block after another, `#` starts a comment):
//!
//! ```text
//! AUV 1
//! INITIAL
//! CONNECT 2
//! YOYO 8 4; CANCONNECT(2)
//! END
//! ```
//!
//! Rationales follow the action after `;`, as in the paper (IV-D):
//! `AT(x, y)`, `NEAR(x, y, dx, dy)`, `CANCONNECT(j)`.
//!
//! A rendezvous may join more than two AUVs: `CONNECT j k …` completes when
//! the AUV is linked with every listed partner, and `CANCONNECT(j, k, …)`
//! holds when it is (docs/DECISIONS.md, N-vehicle teams). [`table1_for`]
//! generates Table I's path flown by N vehicles.
//!
//! Parsing refuses a plan that could never run to END: unmatched CONNECTs,
//! a CONNECT to oneself, coordinates beyond ±`MAX_COORDINATE_KM`, and
//! rendezvous orders that deadlock (the error names the wait-for cycle).

use crate::fedset::Bits;
use crate::params::MAX_COORDINATE_KM;
use glam::DVec2;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;

/// A set of partner AUVs (AUV k is id k of the set), as CONNECT and
/// CANCONNECT list them: a [`Bits`] set, ordered as the number whose bit k
/// is AUV k (rendezvous pairing depends on that order).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, ZeroCopySend)]
pub struct Partners {
    /// Bit k set: AUV k is a partner.
    pub bits: Bits,
}

/// The largest AUV id a partner set can hold.
pub const MAX_AUV_ID: u16 = (crate::fedset::CAPACITY - 1) as u16;

impl Partners {
    /// The empty set.
    pub const NONE: Partners = Partners { bits: Bits::EMPTY };

    /// The set of one AUV.
    pub fn one(auv: u16) -> Partners {
        Partners { bits: Bits::one(auv) }
    }

    /// The set of the given AUVs.
    pub fn of(auvs: impl IntoIterator<Item = u16>) -> Partners {
        Partners { bits: Bits::of(auvs) }
    }

    /// Whether `auv` is in the set.
    pub fn contains(self, auv: u16) -> bool {
        self.bits.contains(auv)
    }

    /// Whether every AUV of `other` is in `self`.
    pub fn covers(self, other: Partners) -> bool {
        other.bits.is_subset(&self.bits)
    }

    /// `self` with `auv`.
    pub(crate) fn with(self, auv: u16) -> Partners {
        let mut bits = self.bits;
        bits.insert(auv);
        Partners { bits }
    }

    /// `self` without `auv`.
    pub fn without(self, auv: u16) -> Partners {
        let mut bits = self.bits;
        bits.remove(auv);
        Partners { bits }
    }

    /// Whether the set has no AUV.
    pub(crate) fn is_empty(&self) -> bool {
        self.bits.is_empty()
    }

    /// The AUV ids, lowest first (one step per member: the wifi gate walks
    /// these on every listen).
    pub fn iter(self) -> impl Iterator<Item = u16> {
        self.bits.iter()
    }

    /// `auv:2`, or `auv:2, auv:3` (for traces).
    pub fn names(self) -> String {
        self.iter().map(|a| format!("auv:{a}")).collect::<Vec<_>>().join(", ")
    }

    fn join(self, sep: &str) -> String {
        self.iter().map(|a| a.to_string()).collect::<Vec<_>>().join(sep)
    }
}

/// The AUV ids, lowest first: `[2, 3]`.
impl Serialize for Partners {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter())
    }
}

/// From a list of AUV ids, each 1 ..= [`MAX_AUV_ID`].
impl<'de> serde::Deserialize<'de> for Partners {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let ids = Vec::<u16>::deserialize(d)?;
        if let Some(bad) = ids.iter().find(|a| !(1..=MAX_AUV_ID).contains(a)) {
            return Err(serde::de::Error::custom(format!("AUV id {bad} is not 1 ..= {MAX_AUV_ID}")));
        }
        Ok(Partners::of(ids))
    }
}

/// As in a plan: `2`, or `2 3`.
impl fmt::Display for Partners {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.join(" "))
    }
}

/// One action of MODEL.md §3.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Action {
    /// The start (takes no time).
    Initial,
    /// Go to (x, y) on the surface, km.
    Goto(DVec2),
    /// Dive to (x, y), km, and surface there, displaced by the current.
    Yoyo(DVec2),
    /// Listen for these partners until linked with each, or until the limit.
    Connect(Partners),
    /// One exchange with the central planner.
    Satellite,
    /// This AUV is done.
    End,
}

/// One rationale of MODEL.md §5.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Rationale {
    /// The AUV is within the GPS tolerance of (x, y), km (eq. 2).
    At(DVec2),
    /// The AUV is strictly within `tol` of `at` in x and in y, km (eq. 3).
    Near {
        /// The location, km.
        at: DVec2,
        /// The tolerance (dx, dy), km.
        tol: DVec2,
    },
    /// The AUV is linked with these partners (eq. 4).
    CanConnect(Partners),
}

impl Rationale {
    /// Which of the three rationales it is.
    pub(crate) fn kind(&self) -> RationaleKind {
        match self {
            Rationale::At(_) => RationaleKind::At,
            Rationale::Near { .. } => RationaleKind::Near,
            Rationale::CanConnect(_) => RationaleKind::CanConnect,
        }
    }
}

/// The kind of a rationale, as used by policy β sets.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, serde::Deserialize, ZeroCopySend)]
pub enum RationaleKind {
    /// [`Rationale::At`].
    At,
    /// [`Rationale::Near`].
    Near,
    /// [`Rationale::CanConnect`].
    CanConnect,
}

impl RationaleKind {
    /// Every kind, in this order.
    pub(crate) const ALL: [RationaleKind; 3] = [RationaleKind::At, RationaleKind::Near, RationaleKind::CanConnect];

    /// The name as the plan text writes it: `AT`, `NEAR`, `CANCONNECT`.
    pub(crate) fn name(self) -> &'static str {
        match self {
            RationaleKind::At => "AT",
            RationaleKind::Near => "NEAR",
            RationaleKind::CanConnect => "CANCONNECT",
        }
    }

    /// The kind named `s` (any case).
    pub(crate) fn parse(s: &str) -> Option<Self> {
        RationaleKind::ALL.into_iter().find(|k| k.name().eq_ignore_ascii_case(s))
    }
}

/// One plan step: an action and the rationales it carries.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Step {
    /// What the AUV does.
    pub action: Action,
    /// What must hold when the action completes (MODEL.md §5).
    pub rationales: Vec<Rationale>,
    /// 1-based line in the plan text, for error messages.
    pub line: usize,
    /// A CONNECT the AUV adds itself to decide a CANCONNECT carried by a move
    /// that the plan does not follow with that CONNECT (see [`insert_implicit_connects`]).
    pub implicit: bool,
}

/// A rendezvous: matched CONNECTs of two or more AUVs (MODEL.md §2), each
/// member's CONNECT listing exactly the other members.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rendezvous {
    /// Index in [`TeamPlan::rendezvous`].
    pub id: u32,
    /// Lowest id first.
    pub members: Vec<u16>,
    /// Step index of the CONNECT in each member's plan, same order as `members`.
    pub steps: Vec<usize>,
    /// The location: the end point of the move preceding the CONNECT, if any.
    pub location: Vec<Option<DVec2>>,
}

/// The team plan, validated: every CONNECT is paired.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeamPlan {
    /// Steps of AUV i at index i-1.
    pub auvs: Vec<Vec<Step>>,
    /// Every rendezvous, indexed by id.
    pub rendezvous: Vec<Rendezvous>,
    /// `(auv, step) -> rendezvous id` for CONNECT steps.
    #[serde(skip)]
    pub connect_index: BTreeMap<(u16, usize), u32>,
}

/// A plan that could not be read, with the line (and column) it fails at.
/// Column 0: the problem spans several lines, which the message names
/// (`line` is the first of them).
#[derive(Clone, Debug, PartialEq)]
pub struct PlanError {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, or 0 when the problem spans several lines.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.column == 0 {
            f.write_str(&self.message)
        } else {
            write!(f, "plan line {}, column {}: {}", self.line, self.column, self.message)
        }
    }
}

impl std::error::Error for PlanError {}

/// A plan error; the plan's tokens it quotes are shown safely ([`crate::shown`]).
fn err(line: usize, column: usize, message: impl Into<String>) -> PlanError {
    PlanError { line, column, message: crate::shown::message(&message.into(), crate::shown::TOKEN_CHARS) }
}

impl TeamPlan {
    /// Parses and validates the plan text.
    pub fn parse(text: &str) -> Result<TeamPlan, PlanError> {
        let mut auvs: BTreeMap<u16, (usize, Vec<Step>)> = BTreeMap::new();
        let mut current: Option<u16> = None;
        for (n, raw) in text.lines().enumerate() {
            let line = n + 1;
            let body = raw.split('#').next().unwrap_or("");
            if body.trim().is_empty() {
                continue;
            }
            let indent = body.len() - body.trim_start().len();
            let mut words = body.split_whitespace();
            let head = words.next().unwrap_or("");
            if head.eq_ignore_ascii_case("AUV") {
                let rest: Vec<&str> = words.collect();
                let id = match rest.as_slice() {
                    [n] => n.parse::<u16>().ok().filter(|n| *n >= 1),
                    _ => None,
                }
                .ok_or_else(|| err(line, indent + 4, "expected `AUV <id>` with an id of 1 or more"))?;
                if auvs.contains_key(&id) {
                    return Err(err(line, indent + 1, format!("AUV {id} is declared twice")));
                }
                auvs.insert(id, (line, Vec::new()));
                current = Some(id);
                continue;
            }
            let id = current.ok_or_else(|| err(line, indent + 1, "a step before any `AUV <id>` header"))?;
            let step = parse_step(body, line)?;
            auvs.get_mut(&id).expect("declared").1.push(step);
        }
        if auvs.is_empty() {
            return Err(err(1, 1, "the plan declares no AUV (expected `AUV 1` …)"));
        }
        let n = auvs.len() as u16;
        for (k, id) in auvs.keys().enumerate() {
            if *id != k as u16 + 1 {
                let line = auvs[id].0;
                return Err(err(line, 1, format!("AUV ids must be 1..{n} without gaps; found AUV {id}")));
            }
        }
        let mut auvs: Vec<(usize, Vec<Step>)> = auvs.into_values().collect();
        for (_, steps) in &mut auvs {
            insert_implicit_connects(steps);
        }
        validate_steps(&auvs)?;
        let steps: Vec<Vec<Step>> = auvs.into_iter().map(|(_, s)| s).collect();
        let (rendezvous, connect_index) = pair_connects(&steps)?;
        let plan = TeamPlan { auvs: steps, rendezvous, connect_index };
        plan.check_rendezvous_order()?;
        Ok(plan)
    }

    /// The team's size.
    pub(crate) fn n_auvs(&self) -> usize {
        self.auvs.len()
    }

    /// The steps of AUV `auv` (1-based).
    pub(crate) fn steps(&self, auv: u16) -> &[Step] {
        &self.auvs[auv as usize - 1]
    }

    /// The rendezvous a CONNECT step belongs to.
    pub fn rendezvous_of(&self, auv: u16, step: usize) -> Option<&Rendezvous> {
        self.connect_index.get(&(auv, step)).map(|id| &self.rendezvous[*id as usize])
    }

    /// Refuses rendezvous orders that can never complete. Steps through every
    /// AUV's sequence of rendezvous, completing one when all its members have
    /// reached their CONNECT of it; if the AUVs get stuck before their last,
    /// each stuck AUV waits for a member that is stuck at an earlier one, and
    /// the error names a cycle of that wait-for graph with the plan lines.
    fn check_rendezvous_order(&self) -> Result<(), PlanError> {
        let n = self.n_auvs();
        // AUV i's rendezvous ids in plan order (`connect_index` is ordered by (auv, step)).
        let mut order: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (&(auv, _), &id) in &self.connect_index {
            order[auv as usize - 1].push(id);
        }
        let mut at = vec![0usize; n];
        let current = |at: &[usize], auv: u16| order[auv as usize - 1].get(at[auv as usize - 1]).copied();
        loop {
            let mut progress = false;
            for r in &self.rendezvous {
                if r.members.iter().all(|m| current(&at, *m) == Some(r.id)) {
                    for m in &r.members {
                        at[*m as usize - 1] += 1;
                    }
                    progress = true;
                }
            }
            if !progress {
                break;
            }
        }
        // A stuck AUV, at rendezvous r: it waits for the lowest member not at r.
        // That member has not passed r either (r never completed), so it is stuck too.
        let waits = |auv: u16| -> Option<(usize, u16)> {
            let r = &self.rendezvous[current(&at, auv)? as usize];
            let me = r.members.iter().position(|m| *m == auv).expect("a member");
            let other = *r.members.iter().find(|m| **m != auv && current(&at, **m) != Some(r.id))?;
            Some((self.steps(auv)[r.steps[me]].line, other))
        };
        let Some(first) = (1..=n as u16).find(|a| waits(*a).is_some()) else { return Ok(()) };
        let mut path = vec![first];
        let cycle = loop {
            let (_, next) = waits(*path.last().expect("non-empty")).expect("a stuck AUV waits for a stuck one");
            if let Some(k) = path.iter().position(|a| *a == next) {
                break path.split_off(k);
            }
            path.push(next);
        };
        let low = (0..cycle.len()).min_by_key(|k| cycle[*k]).expect("non-empty");
        let cycle: Vec<u16> = cycle[low..].iter().chain(&cycle[..low]).copied().collect();
        let mut message = String::from("the rendezvous can never complete: ");
        for (k, auv) in cycle.iter().enumerate() {
            let (line, other) = waits(*auv).expect("stuck");
            if k > 0 {
                message.push_str(", which");
            } else {
                message.push_str(&format!("AUV {auv}"));
            }
            message.push_str(&format!(" waits (line {line}) for AUV {other}"));
        }
        Err(err(waits(cycle[0]).expect("stuck").0, 0, message))
    }

    /// The canonical text, as it is delivered to the AUVs.
    pub fn encode(&self, with_rationales: bool) -> String {
        let mut out = String::new();
        for (i, steps) in self.auvs.iter().enumerate() {
            out.push_str(&format!("AUV {}\n", i + 1));
            for s in steps.iter().filter(|s| !s.implicit) {
                out.push_str(&s.action.to_string());
                if with_rationales {
                    for r in &s.rationales {
                        out.push_str(&format!("; {r}"));
                    }
                }
                out.push('\n');
            }
        }
        out
    }

    /// Encoded size in bytes with and without rationales (the paper's IV-D cost).
    pub fn encoded_bytes(&self) -> (usize, usize) {
        (self.encode(true).len(), self.encode(false).len())
    }
}

fn parse_step(body: &str, line: usize) -> Result<Step, PlanError> {
    let mut parts = body.split(';');
    let action_text = parts.next().unwrap_or("");
    let action_col = action_text.len() - action_text.trim_start().len() + 1;
    let mut words = action_text.split_whitespace();
    let name = words.next().unwrap_or("");
    let args: Vec<&str> = words.collect();
    let num = |k: usize| -> Result<f64, PlanError> {
        let w = args[k];
        let col = action_text.find(w).unwrap_or(0) + 1;
        let v: f64 = w.parse().map_err(|_| err(line, col, format!("`{w}` is not a number")))?;
        if !v.is_finite() {
            Err(err(line, col, format!("`{w}` is not a finite number")))
        } else if v.abs() > MAX_COORDINATE_KM {
            Err(err(line, col, format!("`{w}` is beyond ±{MAX_COORDINATE_KM} km")))
        } else {
            Ok(v)
        }
    };
    let arity = |k: usize| -> Result<(), PlanError> {
        if args.len() == k {
            Ok(())
        } else {
            Err(err(line, action_col, format!("{} takes {k} argument(s), found {}", name.to_uppercase(), args.len())))
        }
    };
    let action = match name.to_ascii_uppercase().as_str() {
        "INITIAL" => arity(0).map(|_| Action::Initial)?,
        "END" => arity(0).map(|_| Action::End)?,
        "SATELLITE" => arity(0).map(|_| Action::Satellite)?,
        "GOTO" => {
            arity(2)?;
            Action::Goto(DVec2::new(num(0)?, num(1)?))
        }
        "YOYO" => {
            arity(2)?;
            Action::Yoyo(DVec2::new(num(0)?, num(1)?))
        }
        "CONNECT" => {
            if args.is_empty() {
                return Err(err(line, action_col, "CONNECT takes one or more partner ids, found none"));
            }
            let mut partners = Partners::NONE;
            for a in &args {
                // The column only for the error: finding it for every id
                // would make a line of a large team's CONNECT quadratic.
                let col = || action_text.find(a).unwrap_or(0) + 1;
                partners =
                    partners.with(partner_id(a).ok_or_else(|| err(line, col(), format!("`{a}` is not an AUV id")))?);
            }
            Action::Connect(partners)
        }
        other => {
            return Err(err(
                line,
                action_col,
                format!("unknown action `{other}` (expected INITIAL, GOTO, YOYO, CONNECT, SATELLITE or END)"),
            ))
        }
    };
    let mut rationales = Vec::new();
    let mut offset = action_text.len() + 1;
    for part in parts {
        let col = offset + part.len() - part.trim_start().len() + 1;
        offset += part.len() + 1;
        let text = part.trim();
        if text.is_empty() {
            continue; // a trailing `;` as in the paper's `CANCONNECT(2);`
        }
        rationales.push(parse_rationale(text, line, col)?);
    }
    Ok(Step { action, rationales, line, implicit: false })
}

fn parse_rationale(text: &str, line: usize, col: usize) -> Result<Rationale, PlanError> {
    let (name, rest) = text
        .split_once('(')
        .ok_or_else(|| err(line, col, format!("rationale `{text}` needs arguments in parentheses")))?;
    let inner = rest
        .strip_suffix(')')
        .ok_or_else(|| err(line, col, format!("rationale `{text}` is missing its closing `)`")))?;
    let args: Vec<&str> = inner.split(',').map(str::trim).filter(|a| !a.is_empty()).collect();
    let nums = |k: usize| -> Result<Vec<f64>, PlanError> {
        if args.len() != k {
            return Err(err(line, col, format!("{} takes {k} argument(s), found {}", name.trim(), args.len())));
        }
        args.iter()
            .map(|a| match a.parse::<f64>() {
                Ok(v) if v.is_finite() && v.abs() <= MAX_COORDINATE_KM => Ok(v),
                Ok(v) if v.is_finite() => Err(err(line, col, format!("`{a}` is beyond ±{MAX_COORDINATE_KM} km"))),
                _ => Err(err(line, col, format!("`{a}` is not a finite number"))),
            })
            .collect()
    };
    let kind = RationaleKind::parse(name.trim()).ok_or_else(|| {
        err(line, col, format!("unknown rationale `{}` (expected AT, NEAR or CANCONNECT)", name.trim()))
    })?;
    Ok(match kind {
        RationaleKind::At => {
            let v = nums(2)?;
            Rationale::At(DVec2::new(v[0], v[1]))
        }
        RationaleKind::Near => {
            let v = nums(4)?;
            if v[2] <= 0.0 || v[3] <= 0.0 {
                return Err(err(line, col, "NEAR thresholds dx, dy must be positive"));
            }
            Rationale::Near { at: DVec2::new(v[0], v[1]), tol: DVec2::new(v[2], v[3]) }
        }
        RationaleKind::CanConnect => {
            if args.is_empty() {
                return Err(err(line, col, "CANCONNECT takes one or more partner ids, found none"));
            }
            let mut partners = Partners::NONE;
            for a in &args {
                partners =
                    partners.with(partner_id(a).ok_or_else(|| err(line, col, format!("`{a}` is not an AUV id")))?);
            }
            Rationale::CanConnect(partners)
        }
    })
}

/// An AUV id a partner set can hold (1 ..= `MAX_AUV_ID`).
fn partner_id(text: &str) -> Option<u16> {
    text.parse::<u16>().ok().filter(|j| (1..=MAX_AUV_ID).contains(j))
}

/// Table I's path (MODEL.md §2) flown by `n` AUVs, as the paper's two fly it
/// at different depths: every rendezvous joins the whole team. For n = 2 it
/// is Table I exactly.
pub fn table1_for(n: u16) -> String {
    const LEGS: [(f64, f64); 6] = [(8.0, 4.0), (1.0, 5.0), (8.0, 6.0), (1.0, 7.0), (8.0, 8.0), (1.0, 9.0)];
    let mut text = String::new();
    for me in 1..=n {
        let others = Partners::of((1..=n).filter(|a| *a != me));
        text.push_str(&format!("AUV {me}\nINITIAL\n"));
        for (x, y) in LEGS {
            text.push_str(&format!("CONNECT {others}\nYOYO {x} {y}; CANCONNECT({})\n", others.join(", ")));
        }
        text.push_str("END\n\n");
    }
    text
}

/// `CANCONNECT(j)` holds only when the AUV *is linked* with j (eq. 4), so a move
/// carrying it is always followed by a `CONNECT j` that decides stage 2. Where
/// the plan does not write that CONNECT (Table I's last YOYO before END), the
/// AUV adds it; this is what makes Table I's completion Σ legs / v + 7·c_w.
fn insert_implicit_connects(steps: &mut Vec<Step>) {
    let mut k = 0;
    while k < steps.len() {
        if matches!(steps[k].action, Action::Goto(_) | Action::Yoyo(_)) {
            for r in steps[k].rationales.clone() {
                if let Rationale::CanConnect(j) = r {
                    if steps.get(k + 1).map(|s| s.action) != Some(Action::Connect(j)) {
                        let line = steps[k].line;
                        steps.insert(
                            k + 1,
                            Step { action: Action::Connect(j), rationales: vec![], line, implicit: true },
                        );
                    }
                }
            }
        }
        k += 1;
    }
}

/// Structural rules: INITIAL first, END last, partners exist, CANCONNECT(j) on a
/// move is followed by the CONNECT j it guards.
fn validate_steps(auvs: &[(usize, Vec<Step>)]) -> Result<(), PlanError> {
    let n = auvs.len() as u16;
    for (k, (header, steps)) in auvs.iter().enumerate() {
        let me = k as u16 + 1;
        let first = steps.first().ok_or_else(|| err(*header, 1, format!("AUV {me} has no steps")))?;
        if first.action != Action::Initial {
            return Err(err(first.line, 1, format!("AUV {me}'s plan must start with INITIAL")));
        }
        let last = steps.last().expect("non-empty");
        if last.action != Action::End {
            return Err(err(last.line, 1, format!("AUV {me}'s plan must finish with END")));
        }
        for (s, step) in steps.iter().enumerate() {
            if s > 0 && step.action == Action::Initial {
                return Err(err(step.line, 1, "INITIAL may only be the first step"));
            }
            if s + 1 < steps.len() && step.action == Action::End {
                return Err(err(step.line, 1, "END must be the last step"));
            }
            let partner_ok = |p: Partners| p.iter().all(|j| j != me && j <= n);
            if let Action::Connect(j) = step.action {
                if j.contains(me) {
                    return Err(err(step.line, 1, format!("AUV {me} cannot CONNECT to itself")));
                }
                if !partner_ok(j) {
                    return Err(err(step.line, 1, format!("CONNECT {j}: no such partner for AUV {me} (team of {n})")));
                }
            }
            for r in &step.rationales {
                if let Rationale::CanConnect(j) = r {
                    if j.contains(me) {
                        return Err(err(step.line, 1, format!("{r}: AUV {me} cannot CONNECT to itself")));
                    }
                    if !partner_ok(*j) {
                        return Err(err(step.line, 1, format!("{r}: no such partner for AUV {me}")));
                    }
                    let guarded = match step.action {
                        Action::Connect(c) => c == *j,
                        _ => steps.get(s + 1).map(|n| n.action) == Some(Action::Connect(*j)),
                    };
                    if !guarded {
                        return Err(err(
                            step.line,
                            1,
                            format!("{r} must be carried by CONNECT {j} or by the step just before it"),
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

type Pairing = (Vec<Rendezvous>, BTreeMap<(u16, usize), u32>);

/// Matches CONNECTs into rendezvous. AUV i's k-th CONNECT listing partners P
/// belongs to the group M = P ∪ {i}; it meets the k-th CONNECT of every other
/// member j of M whose CONNECT lists M \ {j}. Groups are numbered by their
/// lowest member, then the group, then k (for two AUVs: pair, then k).
fn pair_connects(auvs: &[Vec<Step>]) -> Result<Pairing, PlanError> {
    let location = |steps: &[Step], s: usize| -> Option<DVec2> {
        match s.checked_sub(1).map(|p| steps[p].action) {
            Some(Action::Goto(p)) | Some(Action::Yoyo(p)) => Some(p),
            _ => None,
        }
    };
    // (group, member) -> step indices of the member's CONNECTs of that group, in plan order.
    let mut lists: BTreeMap<(Partners, u16), Vec<usize>> = BTreeMap::new();
    for (k, steps) in auvs.iter().enumerate() {
        let me = k as u16 + 1;
        for (s, step) in steps.iter().enumerate() {
            if let Action::Connect(p) = step.action {
                lists.entry((p.with(me), me)).or_default().push(s);
            }
        }
    }
    let mut groups: Vec<Partners> = lists.keys().map(|(g, _)| *g).collect();
    groups.dedup();
    // By lowest member, then by the rest of the group.
    groups.sort_by_key(|g| (g.iter().next(), g.iter().collect::<Vec<_>>()));
    let mut rendezvous = Vec::new();
    let mut index = BTreeMap::new();
    let empty = Vec::new();
    for g in groups {
        let members: Vec<u16> = g.iter().collect();
        let counts: Vec<&Vec<usize>> = members.iter().map(|m| lists.get(&(g, *m)).unwrap_or(&empty)).collect();
        let most = counts.iter().map(|c| c.len()).max().unwrap_or(0);
        if let Some(short) = members.iter().zip(&counts).position(|(_, c)| c.len() < most) {
            // Name a CONNECT of a member that has more of them than `short`.
            let k = counts[short].len();
            let (who, list) = members.iter().zip(&counts).find(|(_, c)| c.len() > k).expect("some has more");
            let line = auvs[*who as usize - 1][list[k]].line;
            let missing = members[short];
            let theirs = Partners::of(members.iter().copied().filter(|m| *m != missing));
            return Err(err(
                line,
                1,
                format!(
                    "CONNECT {} of AUV {who} has no matching CONNECT {theirs} in AUV {missing}'s plan",
                    Partners::of(members.iter().copied().filter(|m| m != who))
                ),
            ));
        }
        for k in 0..most {
            let id = rendezvous.len() as u32;
            let steps: Vec<usize> = counts.iter().map(|c| c[k]).collect();
            for (m, s) in members.iter().zip(&steps) {
                index.insert((*m, *s), id);
            }
            rendezvous.push(Rendezvous {
                id,
                location: members.iter().zip(&steps).map(|(m, s)| location(&auvs[*m as usize - 1], *s)).collect(),
                members: members.clone(),
                steps,
            });
        }
    }
    Ok((rendezvous, index))
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Action::Initial => write!(f, "INITIAL"),
            Action::Goto(p) => write!(f, "GOTO {} {}", p.x, p.y),
            Action::Yoyo(p) => write!(f, "YOYO {} {}", p.x, p.y),
            Action::Connect(j) => write!(f, "CONNECT {j}"),
            Action::Satellite => write!(f, "SATELLITE"),
            Action::End => write!(f, "END"),
        }
    }
}

impl fmt::Display for Rationale {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rationale::At(p) => write!(f, "AT({}, {})", p.x, p.y),
            Rationale::Near { at, tol } => {
                write!(f, "NEAR({}, {}, {}, {})", at.x, at.y, tol.x, tol.y)
            }
            Rationale::CanConnect(j) => write!(f, "CANCONNECT({})", j.join(", ")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE1: &str = include_str!("../../../configs/table1.plan");

    #[test]
    fn table1_parses_into_seven_rendezvous() {
        let plan = TeamPlan::parse(TABLE1).unwrap();
        assert_eq!(plan.n_auvs(), 2);
        assert_eq!(plan.steps(1).len(), 15, "14 written steps and one implicit CONNECT before END");
        assert_eq!(plan.rendezvous.len(), 7);
        assert_eq!(plan.rendezvous[1].location[0], Some(DVec2::new(8.0, 4.0)));
        assert_eq!(plan.rendezvous[0].location, [None, None]);
        assert_eq!(plan.steps(2)[2].rationales, vec![Rationale::CanConnect(Partners::one(1))]);
    }

    #[test]
    fn encoding_with_rationales_is_larger_and_reparses() {
        let plan = TeamPlan::parse(TABLE1).unwrap();
        let (with, without) = plan.encoded_bytes();
        assert!(with > without);
        assert_eq!(with - without, 12 * "; CANCONNECT(1)".len());
        let again = TeamPlan::parse(&plan.encode(true)).unwrap();
        assert_eq!(again.encode(true), plan.encode(true));
        assert_eq!(again.rendezvous, plan.rendezvous);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = TeamPlan::parse("AUV 1\nINITIAL\nFLY 1 2\nEND\n").unwrap_err();
        assert_eq!((e.line, e.column), (3, 1));
        assert!(e.message.contains("unknown action `FLY`"), "{e}");
        let e = TeamPlan::parse("AUV 1\nINITIAL\nGOTO 1 x\nEND\n").unwrap_err();
        assert_eq!((e.line, e.column), (3, 8));
        let e = TeamPlan::parse("AUV 1\nINITIAL\nGOTO 1 2; FOO(1)\nEND\n").unwrap_err();
        assert_eq!((e.line, e.column), (3, 11));
        assert!(e.message.contains("unknown rationale"), "{e}");
    }

    #[test]
    fn unmatched_connect_is_refused_with_its_line() {
        let text = "AUV 1\nINITIAL\nCONNECT 2\nCONNECT 2\nEND\nAUV 2\nINITIAL\nCONNECT 1\nEND\n";
        let e = TeamPlan::parse(text).unwrap_err();
        assert_eq!(e.line, 4);
        assert!(e.message.contains("no matching CONNECT 1"), "{e}");
    }

    #[test]
    fn canconnect_without_its_connect_gets_an_implicit_one() {
        let text = "AUV 1\nINITIAL\nYOYO 1 1; CANCONNECT(2)\nEND\nAUV 2\nINITIAL\nYOYO 1 1; CANCONNECT(1)\nEND\n";
        let plan = TeamPlan::parse(text).unwrap();
        assert_eq!(plan.steps(1)[2].action, Action::Connect(Partners::one(2)));
        assert!(plan.steps(1)[2].implicit);
        assert_eq!(plan.rendezvous.len(), 1);
        assert!(!plan.encode(true).contains("CONNECT 2\n"));
        // One-sided: the partner has no matching CONNECT.
        let text = "AUV 1\nINITIAL\nYOYO 1 1; CANCONNECT(2)\nEND\nAUV 2\nINITIAL\nEND\n";
        let e = TeamPlan::parse(text).unwrap_err();
        assert_eq!(e.line, 3);
    }

    #[test]
    fn the_generated_team_plan_is_table1_for_two_and_joins_everyone_for_more() {
        let (two, table1) = (TeamPlan::parse(&table1_for(2)).unwrap(), TeamPlan::parse(TABLE1).unwrap());
        // The same plan; only the line numbers differ (Table I's file has comments).
        assert_eq!(two.encode(true), table1.encode(true));
        assert_eq!(two.rendezvous, table1.rendezvous);
        let eight = TeamPlan::parse(&table1_for(8)).unwrap();
        assert_eq!(eight.n_auvs(), 8);
        assert_eq!(eight.rendezvous.len(), 7);
        assert!(eight.rendezvous.iter().all(|r| r.members == (1..=8).collect::<Vec<u16>>()));
        assert_eq!(eight.steps(3)[1].action, Action::Connect(Partners::of([1, 2, 4, 5, 6, 7, 8])));
        assert!(eight.encode(true).contains("YOYO 8 4; CANCONNECT(1, 2, 4, 5, 6, 7, 8)"));
    }

    #[test]
    fn a_three_way_connect_must_be_matched_by_every_member() {
        let ok =
            "AUV 1\nINITIAL\nCONNECT 2 3\nEND\nAUV 2\nINITIAL\nCONNECT 1 3\nEND\nAUV 3\nINITIAL\nCONNECT 1 2\nEND\n";
        assert_eq!(TeamPlan::parse(ok).unwrap().rendezvous[0].members, vec![1, 2, 3]);
        let bad = "AUV 1\nINITIAL\nCONNECT 2 3\nEND\nAUV 2\nINITIAL\nCONNECT 1 3\nEND\nAUV 3\nINITIAL\nEND\n";
        let e = TeamPlan::parse(bad).unwrap_err();
        assert!(e.message.contains("no matching CONNECT 1 2 in AUV 3's plan"), "{e}");
    }

    #[test]
    fn a_connect_to_oneself_is_named_as_such() {
        let text = "AUV 1\nINITIAL\nCONNECT 1\nEND\nAUV 2\nINITIAL\nEND\n";
        let e = TeamPlan::parse(text).unwrap_err();
        assert_eq!(e.to_string(), "plan line 3, column 1: AUV 1 cannot CONNECT to itself");
        let text = "AUV 1\nINITIAL\nCONNECT 2\nEND\nAUV 2\nINITIAL\nCONNECT 1 2\nEND\n";
        assert_eq!(
            TeamPlan::parse(text).unwrap_err().to_string(),
            "plan line 7, column 1: AUV 2 cannot CONNECT to itself"
        );
        let text = "AUV 1\nINITIAL\nYOYO 1 1; CANCONNECT(1)\nEND\nAUV 2\nINITIAL\nEND\n";
        let e = TeamPlan::parse(text).unwrap_err();
        assert_eq!(e.to_string(), "plan line 3, column 1: CANCONNECT(1): AUV 1 cannot CONNECT to itself");
    }

    const CYCLE3: &str = "AUV 1\nINITIAL\nCONNECT 2\nYOYO 2 2\nCONNECT 3\nEND\n\
                          AUV 2\nINITIAL\nCONNECT 3\nCONNECT 1\nEND\n\
                          AUV 3\nINITIAL\nGOTO 1 1\nCONNECT 1\nCONNECT 2\nEND\n";

    #[test]
    fn a_rendezvous_order_that_can_never_complete_names_its_cycle() {
        let e = TeamPlan::parse(CYCLE3).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the rendezvous can never complete: AUV 1 waits (line 3) for AUV 2, \
             which waits (line 9) for AUV 3, which waits (line 15) for AUV 1"
        );
        assert_eq!(e.line, 3);
        // A two-cycle through a three-way rendezvous: AUV 3 is at it, AUV 1 is not.
        let text = "AUV 1\nINITIAL\nCONNECT 2\nCONNECT 2 3\nEND\n\
                    AUV 2\nINITIAL\nCONNECT 1 3\nCONNECT 1\nEND\n\
                    AUV 3\nINITIAL\nCONNECT 1 2\nEND\n";
        let e = TeamPlan::parse(text).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the rendezvous can never complete: AUV 1 waits (line 3) for AUV 2, which waits (line 8) for AUV 1"
        );
        // Only the cycle is named, not a stuck AUV waiting on it (AUV 1 on AUV 2).
        let text = "AUV 1\nINITIAL\nCONNECT 2\nEND\n\
                    AUV 2\nINITIAL\nCONNECT 3\nCONNECT 1\nCONNECT 4\nEND\n\
                    AUV 3\nINITIAL\nCONNECT 4\nCONNECT 2\nEND\n\
                    AUV 4\nINITIAL\nCONNECT 2\nCONNECT 3\nEND\n";
        assert_eq!(
            TeamPlan::parse(text).unwrap_err().to_string(),
            "the rendezvous can never complete: AUV 2 waits (line 7) for AUV 3, \
             which waits (line 13) for AUV 4, which waits (line 18) for AUV 2"
        );
    }

    #[test]
    fn rendezvous_orders_that_can_complete_pass() {
        // Interleaved but completable: 1-2, then 1-3, then 2-3.
        let text = "AUV 1\nINITIAL\nCONNECT 2\nCONNECT 3\nEND\n\
                    AUV 2\nINITIAL\nCONNECT 1\nCONNECT 3\nEND\n\
                    AUV 3\nINITIAL\nCONNECT 1\nCONNECT 2\nEND\n";
        assert_eq!(TeamPlan::parse(text).unwrap().rendezvous.len(), 3);
        // Pairs and the whole team mixed, as in tests/cosim.rs's three-AUV plan.
        let text = "AUV 1\nINITIAL\nCONNECT 2\nCONNECT 2 3\nEND\n\
                    AUV 2\nINITIAL\nCONNECT 1\nCONNECT 1 3\nEND\n\
                    AUV 3\nINITIAL\nGOTO 1 5\nCONNECT 1 2\nEND\n";
        TeamPlan::parse(text).unwrap();
        TeamPlan::parse(TABLE1).unwrap();
        for n in [2, 3, 8, 60] {
            TeamPlan::parse(&table1_for(n)).unwrap();
        }
    }

    #[test]
    fn plan_coordinates_are_bounded() {
        let e = TeamPlan::parse("AUV 1\nINITIAL\nGOTO 1 2e6\nEND\n").unwrap_err();
        assert_eq!((e.line, e.column), (3, 8));
        assert!(e.message.contains("beyond ±1000000 km"), "{e}");
        let e = TeamPlan::parse("AUV 1\nINITIAL\nGOTO 1 2; AT(-1e7, 0)\nEND\n").unwrap_err();
        assert!(e.message.contains("`-1e7` is beyond ±1000000 km"), "{e}");
        TeamPlan::parse("AUV 1\nINITIAL\nGOTO -1e6 1e6; AT(-1e6, 1e6)\nEND\n").unwrap();
    }

    proptest::proptest! {
        #[test]
        fn parser_never_panics(text in "(?s).{0,300}") {
            let _ = TeamPlan::parse(&text);
        }

        #[test]
        fn parser_never_panics_on_plan_like_lines(lines in proptest::collection::vec(
            "(AUV|INITIAL|GOTO|YOYO|CONNECT|END|SATELLITE)( -?[0-9x.]{0,4}){0,3}(; (AT|NEAR|CANCONNECT)\\(([0-9.,]{0,8})\\)?)?", 0..12)) {
            let _ = TeamPlan::parse(&lines.join("\n"));
        }
    }
}
