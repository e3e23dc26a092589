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

/// The wall clock the pacer reads and sleeps on: the real one ([`WallClock`]), or a fake one in
/// tests (the schedule checked in closed form).
pub trait Clock {
    fn now(&self) -> Instant;
    fn sleep(&mut self, d: Duration);
}

/// The machine's clock.
pub struct WallClock;

impl Clock for WallClock {
    fn now(&self) -> Instant {
        Instant::now()
    }
    fn sleep(&mut self, d: Duration) {
        std::thread::sleep(d);
    }
}

pub struct Pacer<C: Clock = WallClock> {
    clock: C,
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
        Pacer::with_clock(WallClock, rate, quiet)
    }
}

impl<C: Clock> Pacer<C> {
    pub fn with_clock(clock: C, rate: f64, quiet: bool) -> Self {
        Pacer { clock, rate, origin: None, lateness: Vec::with_capacity(1 << 16), first: None, last: None, behind: 0, quiet }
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
        self.0.borrow_mut().pace(frame.t);
        Ok(())
    }
}

impl<C: Clock> Pacer<C> {
    /// Wait until the frame at sim time `t` is due (see the module's docs).
    pub fn pace(&mut self, t: f64) {
        let now = self.clock.now();
        let (w0, t0) = *self.origin.get_or_insert((now, t));
        self.first.get_or_insert((now, t));
        let due = w0 + Duration::from_secs_f64(((t - t0) / self.rate).max(0.0));
        if due > now {
            self.clock.sleep(due - now);
        }
        let after = self.clock.now();
        let late = after.saturating_duration_since(due).as_secs_f64();
        if late > BEHIND_S {
            if self.behind == 0 && !self.quiet {
                let pace = (t - self.first.map_or(t, |f| f.1)) / after.duration_since(self.first.map_or(after, |f| f.0)).as_secs_f64().max(1e-9);
                eprintln!("quadcpg: warning: this machine cannot keep {}× real time (about {:.2}× so far): going on at the pace it can", self.rate, pace);
            }
            self.behind += 1;
            self.origin = Some((after, t));
        }
        self.lateness.push(late);
        self.last = Some((after, t));
    }

    /// Times the machine fell behind.
    pub fn behind(&self) -> u32 {
        self.behind
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;
    use std::rc::Rc;

    /// A fake clock: time moves only by the pacer's sleeps and by each frame's `work` (the
    /// simulation's cost); it logs every sleep's end.
    struct Fake {
        now: Rc<Cell<Instant>>,
        wakes: Rc<std::cell::RefCell<Vec<Instant>>>,
    }

    impl Clock for Fake {
        fn now(&self) -> Instant {
            self.now.get()
        }
        fn sleep(&mut self, d: Duration) {
            self.now.set(self.now.get() + d);
            self.wakes.borrow_mut().push(self.now.get());
        }
    }

    fn fake() -> (Fake, Rc<Cell<Instant>>, Rc<std::cell::RefCell<Vec<Instant>>>) {
        let now = Rc::new(Cell::new(Instant::now()));
        let wakes = Rc::new(std::cell::RefCell::new(Vec::new()));
        (Fake { now: now.clone(), wakes: wakes.clone() }, now, wakes)
    }

    /// On a machine fast enough, frame k (sim time k·Δ) is released at exactly w₀ + k·Δ / rate,
    /// whatever the work per frame: the schedule is absolute (no drift), lateness 0.
    #[test]
    fn frames_are_released_on_an_absolute_schedule() {
        let (clock, now, wakes) = fake();
        let w0 = now.get();
        let (rate, dt) = (2.0, 0.02);
        let mut p = Pacer::with_clock(clock, rate, true);
        for k in 0..1000u32 {
            p.pace(f64::from(k) * dt);
            // 1 ms … 5 ms of work per frame, below the 10 ms a frame is given.
            now.set(now.get() + Duration::from_micros(1000 + u64::from(k % 5) * 1000));
        }
        let wakes = wakes.borrow();
        assert_eq!(wakes.len(), 999);
        for (k, w) in wakes.iter().enumerate() {
            let due = w0 + Duration::from_secs_f64((k + 1) as f64 * dt / rate);
            let off = if *w > due { *w - due } else { due - *w };
            assert!(off < Duration::from_nanos(1000), "frame {}: {off:?}", k + 1);
        }
        assert_eq!(p.behind(), 0);
        assert!(p.lateness.iter().all(|l| *l == 0.0));
    }

    /// A machine too slow for the rate (30 ms of work for a 10 ms frame): it falls behind once
    /// the lateness passes BEHIND_S, restarts the schedule there instead of racing, and the
    /// report says what it kept.
    #[test]
    fn a_slow_machine_restarts_the_schedule() {
        let (clock, now, _) = fake();
        let mut p = Pacer::with_clock(clock, 1.0, true);
        for k in 0..100u32 {
            p.pace(f64::from(k) * 0.01);
            now.set(now.get() + Duration::from_millis(30));
        }
        // Lateness grows by 20 ms a frame: past 0.1 s at the 6th frame after each restart.
        assert_eq!(p.behind(), 100 / 6);
        assert!(p.lateness.iter().all(|l| *l <= BEHIND_S + 0.02 + 1e-9));
        let r = p.report().unwrap();
        assert!(r.contains("kept only 0.33× real time"), "{r}");
    }
}
