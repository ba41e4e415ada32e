//! Progress of a long run. On a terminal an indicatif bar; otherwise (nohup, a batch queue, a
//! pipe, where a bar draws nothing) a plain line on stderr at the start, about once a minute, and
//! at the end, so that a log shows how far a days-long run has got and when it should finish.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// How often a log line is written when stderr is not a terminal.
const LINE_INTERVAL: Duration = Duration::from_secs(60);

pub enum Progress {
    Hidden,
    Bar(indicatif::ProgressBar),
    Lines(LogLines),
}

pub struct LogLines {
    total: u64,
    first_step: u64,
    started: Instant,
    last_line: Instant,
}

impl Progress {
    /// `at` is the step the run starts from (non-zero when resumed).
    pub fn new(show: bool, total: u64, at: u64) -> Progress {
        if !show {
            return Progress::Hidden;
        }
        if !std::io::stderr().is_terminal() {
            eprintln!("progress: step {at} of {total} ({})", percent(at, total));
            let now = Instant::now();
            return Progress::Lines(LogLines {
                total,
                first_step: at,
                started: now,
                last_line: now,
            });
        }
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} steps ({per_sec}, eta {eta})",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        bar.set_position(at);
        Progress::Bar(bar)
    }

    pub fn set_position(&mut self, step: u64) {
        match self {
            Progress::Hidden => {}
            Progress::Bar(bar) => bar.set_position(step),
            Progress::Lines(lines) => {
                if lines.last_line.elapsed() >= LINE_INTERVAL {
                    lines.last_line = Instant::now();
                    lines.write(step, "progress");
                }
            }
        }
    }

    /// A line about an event of the run (above the bar on a terminal; nothing when hidden).
    pub fn note(&self, line: &str) {
        match self {
            Progress::Hidden => {}
            Progress::Bar(bar) => bar.println(line),
            Progress::Lines(_) => eprintln!("{line}"),
        }
    }

    /// The closing line (log mode) or clearing the bar; `step` is where the run stopped.
    pub fn finish(&mut self, step: u64) {
        match self {
            Progress::Hidden => {}
            Progress::Bar(bar) => bar.finish_and_clear(),
            Progress::Lines(lines) => {
                let what = if step >= lines.total {
                    "done"
                } else {
                    "stopped"
                };
                lines.write(step, what);
            }
        }
    }
}

impl LogLines {
    fn write(&self, step: u64, what: &str) {
        let secs = self.started.elapsed().as_secs_f64();
        let done = step.saturating_sub(self.first_step);
        let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
        let left = if rate > 0.0 {
            format!(
                ", about {} left",
                clock(self.total.saturating_sub(step) as f64 / rate)
            )
        } else {
            String::new()
        };
        let mut err = std::io::stderr().lock();
        // A closed stderr must not stop a run: the line is only a courtesy.
        let _ = writeln!(
            err,
            "{what}: step {step} of {} ({}), {rate:.1} steps/s over {}{left}",
            self.total,
            percent(step, self.total),
            clock(secs)
        );
    }
}

fn percent(step: u64, total: u64) -> String {
    if total == 0 {
        return "100%".into();
    }
    format!("{:.1}%", 100.0 * step as f64 / total as f64)
}

/// Seconds as h:mm:ss.
pub fn clock(secs: f64) -> String {
    let s = secs.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_and_percent_read_as_a_person_expects() {
        assert_eq!(clock(0.0), "0:00:00");
        assert_eq!(clock(59.6), "0:01:00");
        assert_eq!(clock(3.0 * 3600.0 + 62.0), "3:01:02");
        assert_eq!(percent(1, 8), "12.5%");
        assert_eq!(percent(0, 0), "100%");
    }
}
