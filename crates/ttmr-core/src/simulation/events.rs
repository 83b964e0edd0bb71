//! What can happen during a run besides reaching its end.

use serde::{Deserialize, Serialize};

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// A hitch angle reached the jackknife angle (`stop.jackknife_angle`): the run stops there.
    Jackknife {
        /// Which trailer's hitch (1-based: 1 is the hitch on the robot).
        trailer: usize,
        /// Its hitch angle Δθ_i = θ_n,i − θ_(i−1) at the event, rad.
        hitch_angle: f64,
    },
}

impl EventKind {
    /// The kind's name in summary.json and the sweep table: `jackknife`.
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::Jackknife { .. } => "jackknife",
        }
    }

    /// A line for people, e.g. `trailer 1: |hitch angle| = 1.2000 rad`.
    pub fn detail(&self) -> String {
        match self {
            EventKind::Jackknife {
                trailer,
                hitch_angle,
            } => format!(
                "trailer {trailer}: |hitch angle| = {:.4} rad",
                hitch_angle.abs()
            ),
        }
    }
}

/// Something that happened during a run, at time `t`.
///
/// In summary.json: `{"kind": "jackknife", "t": …, "detail": "…", "trailer": 1,
/// "hitch_angle": …}` (the last two are the event's data, `detail` its description).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "EventRecord", try_from = "EventRecord")]
pub struct Event {
    /// What happened.
    pub kind: EventKind,
    /// When, s.
    pub t: f64,
}

impl Event {
    /// The kind's name (`jackknife`).
    pub fn name(&self) -> &'static str {
        self.kind.name()
    }

    /// A line for people (`trailer 1: |hitch angle| = 1.2000 rad`).
    pub fn detail(&self) -> String {
        self.kind.detail()
    }
}

/// An event as written in summary.json.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct EventRecord {
    kind: String,
    t: f64,
    detail: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    trailer: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    hitch_angle: Option<f64>,
}

impl From<Event> for EventRecord {
    fn from(event: Event) -> Self {
        let EventKind::Jackknife {
            trailer,
            hitch_angle,
        } = event.kind;
        EventRecord {
            kind: event.name().to_string(),
            t: event.t,
            detail: event.detail(),
            trailer: Some(trailer),
            hitch_angle: Some(hitch_angle),
        }
    }
}

impl TryFrom<EventRecord> for Event {
    type Error = String;

    fn try_from(record: EventRecord) -> Result<Self, Self::Error> {
        match (record.kind.as_str(), record.trailer, record.hitch_angle) {
            ("jackknife", Some(trailer), Some(hitch_angle)) => Ok(Event {
                kind: EventKind::Jackknife {
                    trailer,
                    hitch_angle,
                },
                t: record.t,
            }),
            (kind, _, _) => Err(format!(
                "event {kind:?} at t = {} s needs kind = \"jackknife\", trailer and hitch_angle",
                record.t
            )),
        }
    }
}
