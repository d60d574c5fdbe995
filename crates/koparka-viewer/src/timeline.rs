//! The timeline: a cursor over a run's recorded states, play and pause at a speed, stepping, a loop range, and jumps between impacts.

/// Playback speeds offered, as simulated seconds per second of wall time.
pub const SPEEDS: [f64; 13] = [1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0];

/// Where the viewer is in a run. `times` below are the run's state times, in order (a pre- and a
/// post-impact state share their instant).
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// The state shown, an index into the run's states.
    pub cursor: usize,
    /// Playing: the cursor follows a clock running at `speed`.
    pub playing: bool,
    /// Simulated seconds per wall second, within [`SPEEDS`]' range.
    pub speed: f64,
    /// Play loops between these instants (seconds) when set.
    pub loop_s: Option<(f64, f64)>,
    /// The impact times are shown relative to, an index into the run's impacts.
    pub selected_impact: Option<usize>,
    /// Simulated time while playing, between states.
    clock_s: f64,
}

impl Default for Timeline {
    fn default() -> Self {
        Self { cursor: 0, playing: false, speed: 0.01, loop_s: None, selected_impact: None, clock_s: 0.0 }
    }
}

impl Timeline {
    /// The time of the state shown, s; `None` for a run without states.
    pub fn time(&self, times: &[f64]) -> Option<f64> {
        times.get(self.cursor).copied()
    }

    /// Keeps the cursor on a state that exists (a live run grows; a new run may be shorter).
    pub fn clamp(&mut self, times: &[f64]) {
        self.cursor = self.cursor.min(times.len().saturating_sub(1));
    }

    /// One recorded state forwards (`+1`) or back (`-1`); stops playing.
    pub fn step(&mut self, times: &[f64], by: i64) {
        self.playing = false;
        if times.is_empty() {
            return;
        }
        self.cursor = (self.cursor as i64 + by).clamp(0, times.len() as i64 - 1) as usize;
        self.clock_s = times[self.cursor];
    }

    /// The last state at or before `t` (the first state when `t` is before them all).
    pub fn seek(&mut self, times: &[f64], t: f64) {
        if times.is_empty() {
            return;
        }
        self.cursor = times.partition_point(|&x| x <= t).saturating_sub(1);
        // Not `clamp`, which panics on the NaN a damaged recording's times could hold.
        self.clock_s = t.max(times[0]).min(times[times.len() - 1]);
    }

    /// The state just after impact `i` (its post-impact state), and selects that impact.
    pub fn to_impact(&mut self, times: &[f64], impacts_s: &[f64], i: usize) {
        let Some(&t) = impacts_s.get(i) else { return };
        self.playing = false;
        self.selected_impact = Some(i);
        self.seek(times, t);
    }

    /// Jumps to the next impact after the cursor (`forward`) or the last one before it.
    pub fn jump_impact(&mut self, times: &[f64], impacts_s: &[f64], forward: bool) {
        let Some(now) = self.time(times) else { return };
        let i = if forward { impacts_s.iter().position(|&t| t > now + 1e-12) } else { impacts_s.iter().rposition(|&t| t < now - 1e-12) };
        if let Some(i) = i {
            self.to_impact(times, impacts_s, i);
        }
    }

    /// Time relative to the selected impact (seconds), if one is selected.
    pub fn since_impact(&self, times: &[f64], impacts_s: &[f64]) -> Option<f64> {
        Some(self.time(times)? - impacts_s.get(self.selected_impact?)?)
    }

    /// Sets the speed, kept within [`SPEEDS`]' range; one that is not finite is ignored.
    pub fn set_speed(&mut self, speed: f64) {
        if speed.is_finite() {
            self.speed = speed.clamp(SPEEDS[0], SPEEDS[SPEEDS.len() - 1]);
        }
    }

    /// The next offered speed up (`faster`) or down from the current one.
    pub fn change_speed(&mut self, faster: bool) {
        let next = if faster {
            SPEEDS.iter().find(|&&s| s > self.speed * (1.0 + 1e-9))
        } else {
            SPEEDS.iter().rev().find(|&&s| s < self.speed * (1.0 - 1e-9))
        };
        if let Some(&s) = next {
            self.speed = s;
        }
    }

    /// Plays or pauses; play from the last state starts again at the first (or the loop's start).
    pub fn toggle_play(&mut self, times: &[f64]) {
        self.playing = !self.playing;
        if self.playing {
            // Play from the start again after the end.
            let at_end = self.cursor + 1 >= times.len();
            let start = self.loop_s.map_or(times.first().copied(), |(a, _)| Some(a));
            if at_end && let Some(a) = start {
                self.seek(times, a);
            } else if let Some(t) = self.time(times) {
                self.clock_s = t;
            }
        }
    }

    /// Moves the cursor on by `wall_s` of wall time while playing; loops in the loop range, and
    /// stops at the end otherwise. Returns whether the cursor moved.
    pub fn advance(&mut self, times: &[f64], wall_s: f64) -> bool {
        if !self.playing || times.is_empty() || !wall_s.is_finite() || wall_s <= 0.0 {
            return false;
        }
        let before = self.cursor;
        let end = times[times.len() - 1];
        self.clock_s += self.speed * wall_s;
        match self.loop_s {
            Some((a, b)) if b > a && (self.clock_s > b || self.clock_s < a) => {
                self.clock_s = a + (self.clock_s - a).rem_euclid(b - a);
            }
            Some((a, b)) if b > a => {}
            _ if self.clock_s >= end => {
                self.clock_s = end;
                self.playing = false;
            }
            _ => {}
        }
        let clock = self.clock_s;
        self.seek(times, clock);
        self.clock_s = clock;
        self.cursor != before
    }
}
