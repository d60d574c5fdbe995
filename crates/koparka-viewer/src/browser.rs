//! The Open dialog drawn in the window: folders and the scenes and recordings in them, or a typed path.

use std::path::PathBuf;

pub struct Browser {
    dir: PathBuf,
    typed: String,
    entries: Vec<(String, bool)>,
    error: Option<String>,
}

impl Browser {
    pub fn new() -> Self {
        let dir = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        let mut b = Self { dir, typed: String::new(), entries: Vec::new(), error: None };
        b.list();
        b
    }

    fn list(&mut self) {
        self.entries.clear();
        self.error = None;
        match std::fs::read_dir(&self.dir) {
            Ok(rd) => {
                for e in rd.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
                    let wanted = name.ends_with(".toml") || name.ends_with(".mcap");
                    if !name.starts_with('.') && (is_dir || wanted) {
                        self.entries.push((name, is_dir));
                    }
                }
                self.entries.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            }
            Err(e) => self.error = Some(format!("cannot list {}: {e}", self.dir.display())),
        }
    }

    /// Draws the dialog; the file chosen, if one was.
    pub fn show(&mut self, ctx: &egui::Context, open: &mut bool) -> Option<PathBuf> {
        let mut chosen = None;
        let mut go = None;
        egui::Window::new("Open a scene or a recording").open(open).default_size([460.0, 420.0]).show(ctx, |ui| {
            ui.horizontal(|ui| {
                if ui.button("⬆ up").clicked() {
                    go = self.dir.parent().map(PathBuf::from);
                }
                ui.monospace(self.dir.display().to_string());
            });
            if let Some(e) = &self.error {
                ui.colored_label(egui::Color32::RED, e);
            }
            egui::ScrollArea::vertical().max_height(300.0).show(ui, |ui| {
                for (name, is_dir) in &self.entries {
                    let label = if *is_dir { format!("📁 {name}/") } else { name.clone() };
                    if ui.selectable_label(false, label).clicked() {
                        let p = self.dir.join(name);
                        if *is_dir { go = Some(p) } else { chosen = Some(p) }
                    }
                }
            });
            ui.separator();
            ui.horizontal(|ui| {
                ui.label("path:");
                let r = ui.text_edit_singleline(&mut self.typed);
                if (ui.button("Open").clicked() || (r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter))))
                    && !self.typed.is_empty()
                {
                    let p = PathBuf::from(self.typed.trim());
                    if p.is_dir() { go = Some(p) } else { chosen = Some(p) }
                }
            });
        });
        if let Some(d) = go {
            self.dir = d;
            self.list();
        }
        chosen
    }
}
