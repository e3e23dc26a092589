//! `run --realtime`: the run paced to the wall clock, frame by frame.
//!
//! A [`Pacer`] is the first of the run's recorders: before each frame reaches the others (the
//! viewer among them) it sleeps until the frame is due, `t / rate` after the first frame. The
//! schedule is absolute (each frame's due time from the first one's), so sleeping never adds up
//! to drift. When the machine cannot keep the pace (a frame more than [`BEHIND_S`] late) it says
//! so in one line, once, and goes on at the pace it can: the schedule restarts from that frame
//! instead of racing to catch up.

use std::time::{Duration, Instant};

use quadcpg::error::Result;
use quadcpg::record::{Frame, Recorder};

/// A frame this late (s) means the machine is slower than the asked pace.
pub const BEHIND_S: f64 = 0.1;

/// The run's duration with `--realtime` and no `--duration` (or `--duration inf`): until stopped
/// (Ctrl-C), within the gate's bound on durations (11.6 days).
pub const UNTIL_STOPPED_S: f64 = 1e6;

pub struct Pacer {
    rate: f64,
    /// The wall instant and sim time the schedule counts from.
    origin: Option<(Instant, f64)>,
    /// Every frame's lateness after its sleep, s.
    lateness: Vec<f64>,
    /// The first frame's wall instant and sim time, and the last's (for the run's pace).
    first: Option<(Instant, f64)>,
    last: Option<(Instant, f64)>,
    behind: u32,
    quiet: bool,
}

impl Pacer {
    pub fn new(rate: f64, quiet: bool) -> Self {
        Pacer { rate, origin: None, lateness: Vec::with_capacity(1 << 16), first: None, last: None, behind: 0, quiet }
    }

    /// One line: the pace kept, the drift of the sim clock against the wall clock at the end,
    /// and the frames' lateness (median, 99th percentile, worst).
    pub fn report(&self) -> Option<String> {
        let ((w0, t0), (w1, t1)) = (self.first?, self.last?);
        let mut late = self.lateness.clone();
        late.sort_by(f64::total_cmp);
        let q = |p: f64| late[((late.len() - 1) as f64 * p).round() as usize] * 1e3;
        let wall = w1.duration_since(w0).as_secs_f64();
        let drift_ms = (wall - (t1 - t0) / self.rate) * 1e3;
        let behind = if self.behind > 0 {
            format!("; the machine kept only {:.2}× real time (fell behind {} time(s))", (t1 - t0) / wall.max(1e-9), self.behind)
        } else {
            String::new()
        };
        Some(format!(
            "paced at {}× real time: {:.2} s of sim in {:.2} s of wall clock (drift {:+.1} ms); frame lateness median {:.2} ms, p99 {:.2} ms, worst {:.2} ms over {} frames{behind}",
            self.rate,
            t1 - t0,
            wall,
            drift_ms,
            q(0.5),
            q(0.99),
            q(1.0),
            late.len()
        ))
    }
}

/// A [`Pacer`] shared with the caller, who reads its report after the run.
pub struct Paced(pub std::rc::Rc<std::cell::RefCell<Pacer>>);

impl Recorder for Paced {
    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        self.0.borrow_mut().record(frame)
    }
}

impl Pacer {
    fn record(&mut self, frame: &Frame<'_>) -> Result<()> {
        let now = Instant::now();
        let (w0, t0) = *self.origin.get_or_insert((now, frame.t));
        self.first.get_or_insert((now, frame.t));
        let due = w0 + Duration::from_secs_f64(((frame.t - t0) / self.rate).max(0.0));
        if due > now {
            std::thread::sleep(due - now);
        }
        let after = Instant::now();
        let late = after.saturating_duration_since(due).as_secs_f64();
        if late > BEHIND_S {
            if self.behind == 0 && !self.quiet {
                let pace = (frame.t - self.first.map_or(frame.t, |f| f.1)) / after.duration_since(self.first.map_or(after, |f| f.0)).as_secs_f64().max(1e-9);
                eprintln!("quadcpg: warning: this machine cannot keep {}× real time (about {:.2}× so far): going on at the pace it can", self.rate, pace);
            }
            self.behind += 1;
            self.origin = Some((after, frame.t));
        }
        self.lateness.push(late);
        self.last = Some((after, frame.t));
        Ok(())
    }
}
