//! The scripted screenshot (`koparka view --screenshot`): wait for the run, pose the cursor on the instant, let the layout settle, ask the painter for the window, and say why when no picture can come.

use std::path::PathBuf;

use super::app::App;
use super::runs::Status;
use koparka_model::PictureTime;

/// The scripted screenshot: draw an instant, save the window, exit.
pub struct Script {
    /// The PNG the window is saved to.
    pub output: PathBuf,
    /// The instant drawn: just after the first impact, or a time.
    pub at: PictureTime,
    stage: Stage,
}

#[derive(Clone, Debug, PartialEq)]
enum Stage {
    /// The run is still arriving.
    Waiting,
    /// The cursor is on the instant; frames left before the picture is asked for (layout settles).
    Posed(u32),
    Requested,
    /// No picture will come, and why: the window exits non-zero with it.
    Failed(String),
}

impl Script {
    /// Saves the window to `output`, instant `at` drawn, once the run is in.
    pub fn new(output: PathBuf, at: PictureTime) -> Self {
        Self { output, at, stage: Stage::Waiting }
    }
}

impl App {
    /// The scripted screenshot's progress: wait for the run, pose, let the layout settle, ask.
    /// A file that does not open, a run that fails and an instant the run lacks end it.
    pub(super) fn script_step(&mut self, ctx: &egui::Context) {
        let Some(script) = &mut self.script else {
            return;
        };
        ctx.request_repaint();
        let Some(run) = self.runs.get(self.active) else {
            if let Some((m, true)) = &self.message {
                script.stage = Stage::Failed(m.clone());
            }
            return;
        };
        match script.stage {
            Stage::Waiting if !run.busy() => {
                script.stage = match (&run.status, run.index_at(script.at)) {
                    (Status::Failed(e), _) => Stage::Failed(format!("the run failed: {e}")),
                    (_, None) => Stage::Failed(format!("{} has no impact to show; give --at a time in seconds", run.label)),
                    (_, Some(i)) => {
                        self.timeline.cursor = i;
                        self.timeline.playing = false;
                        self.timeline.selected_impact = (!run.impacts_s.is_empty()).then_some(0);
                        Stage::Posed(3)
                    }
                };
            }
            Stage::Posed(0) => {
                script.stage = Stage::Requested;
                self.screenshot_to = Some(script.output.clone());
            }
            Stage::Posed(n) => script.stage = Stage::Posed(n - 1),
            _ => {}
        }
    }

    /// Why the script can give no picture, once it knows; the window then exits non-zero.
    pub fn script_failed(&self) -> Option<String> {
        match &self.script.as_ref()?.stage {
            Stage::Failed(why) => Some(why.clone()),
            _ => None,
        }
    }
}
