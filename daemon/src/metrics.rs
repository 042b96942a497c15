//! The measurements behind `/metrics`, kept and written (OpenMetrics text) by the `prometheus-client` crate.

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;

/// The daemon's measurements since it started.
#[derive(Debug)]
pub struct Metrics {
    generation: Histogram,
    cut: Histogram,
    renders: Gauge,
    renders_abandoned: Counter,
}

/// One PNG render being drawn, from [`Metrics::render_started`]: counted in `foldmold_renders_running` until
/// dropped; dropped before [`RenderRunning::finished`] (its client went away), it also counts in
/// `foldmold_renders_abandoned_total`.
#[derive(Debug)]
pub struct RenderRunning<'a> {
    metrics: &'a Metrics,
    finished: bool,
}

impl RenderRunning<'_> {
    /// The render ended (drawn, refused or failed), not abandoned.
    pub fn finished(mut self) {
        self.finished = true;
    }
}

impl Drop for RenderRunning<'_> {
    fn drop(&mut self) {
        self.metrics.renders.dec();
        if !self.finished {
            self.metrics.renders_abandoned.inc();
        }
    }
}

const GENERATION_BOUNDS: &[f64] = &[0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0];
const CUT_BOUNDS: &[f64] = &[
    1.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0,
];

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StateLabel {
    state: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct DeviceLabel {
    device: String,
    state: String,
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics {
            generation: Histogram::new(GENERATION_BOUNDS.iter().copied()),
            cut: Histogram::new(CUT_BOUNDS.iter().copied()),
            renders: Gauge::default(),
            renders_abandoned: Counter::default(),
        }
    }
}

impl Metrics {
    /// Records one pattern generation.
    pub fn generation(&self, seconds: f64) {
        self.generation.observe(seconds);
    }
    /// Records one page cut.
    pub fn cut(&self, seconds: f64) {
        self.cut.observe(seconds);
    }

    /// A PNG render starts drawing (in its process).
    pub fn render_started(&self) -> RenderRunning<'_> {
        self.renders.inc();
        RenderRunning {
            metrics: self,
            finished: false,
        }
    }

    /// The text for `/metrics`: jobs by state (`foldmold_jobs`), generation and cut time
    /// (`foldmold_generation_seconds`, `foldmold_cut_seconds`), device states (`foldmold_device_state`), PNG renders
    /// drawing now (`foldmold_renders_running`) and stopped because their client went away
    /// (`foldmold_renders_abandoned_total`). The job
    /// and device gauges are read at each scrape (from the store and the devices), the histograms are kept.
    pub fn render(
        &self,
        jobs: &[(crate::model::JobState, i64)],
        devices: &[(String, &'static str)],
    ) -> String {
        let mut registry = Registry::default();
        let by_state = Family::<StateLabel, Gauge>::default();
        for (state, n) in jobs {
            by_state
                .get_or_create(&StateLabel {
                    state: state.to_string(),
                })
                .set(*n);
        }
        registry.register("foldmold_jobs", "Jobs in the store by state", by_state);
        // Clones share their counts with the kept histograms.
        registry.register(
            "foldmold_generation_seconds",
            "Time to make a pattern",
            self.generation.clone(),
        );
        registry.register(
            "foldmold_cut_seconds",
            "Time to cut one page",
            self.cut.clone(),
        );
        registry.register(
            "foldmold_renders_running",
            "PNG renders being drawn now",
            self.renders.clone(),
        );
        registry.register(
            "foldmold_renders_abandoned",
            "PNG renders stopped because their client went away",
            self.renders_abandoned.clone(),
        );
        let device_state = Family::<DeviceLabel, Gauge>::default();
        for (id, state) in devices {
            for s in crate::devices::STATE_NAMES {
                device_state
                    .get_or_create(&DeviceLabel {
                        device: escape(id),
                        state: s.to_string(),
                    })
                    .set(i64::from(*state == s));
            }
        }
        registry.register(
            "foldmold_device_state",
            "1 for the state each device is in",
            device_state,
        );
        let mut out = String::new();
        if let Err(e) = prometheus_client::encoding::text::encode(&mut out, &registry) {
            tracing::error!("could not write the metrics: {e}");
        }
        out
    }
}

/// A label value as the text format needs it. The crate writes label values as they are (0.23 does not escape
/// them), and a device id is whatever the configuration says.
fn escape(label: &str) -> String {
    label
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// The media type of [`Metrics::render`]'s text.
pub const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::JobState;

    #[test]
    fn histograms_count_into_every_bucket_above_the_value_and_labels_are_escaped() {
        let m = Metrics::default();
        m.generation(0.3);
        m.generation(7.0);
        let text = m.render(
            &[(JobState::Ready, 2)],
            &[("sim".into(), "idle"), ("a\"b".into(), "cutting")],
        );
        assert!(text.contains("foldmold_jobs{state=\"ready\"} 2"), "{text}");
        assert!(
            text.contains("# TYPE foldmold_generation_seconds histogram"),
            "{text}"
        );
        assert!(
            text.contains("foldmold_generation_seconds_bucket{le=\"0.1\"} 0"),
            "{text}"
        );
        assert!(
            text.contains("foldmold_generation_seconds_bucket{le=\"0.5\"} 1"),
            "{text}"
        );
        assert!(
            text.contains("foldmold_generation_seconds_bucket{le=\"10.0\"} 2"),
            "{text}"
        );
        assert!(
            text.contains("foldmold_generation_seconds_count 2"),
            "{text}"
        );
        assert!(text.contains("foldmold_cut_seconds_count 0"), "{text}");
        let drawn = m.render_started();
        let gone = m.render_started();
        let two = m.render(&[], &[]);
        assert!(two.contains("foldmold_renders_running 2"), "{two}");
        drawn.finished();
        drop(gone);
        let after = m.render(&[], &[]);
        assert!(after.contains("foldmold_renders_running 0"), "{after}");
        assert!(
            after.contains("foldmold_renders_abandoned_total 1"),
            "{after}"
        );
        assert!(
            text.contains("foldmold_device_state{device=\"sim\",state=\"idle\"} 1"),
            "{text}"
        );
        assert!(
            text.contains("foldmold_device_state{device=\"sim\",state=\"cutting\"} 0"),
            "{text}"
        );
        assert!(
            text.contains("foldmold_device_state{device=\"a\\\"b\",state=\"cutting\"} 1"),
            "{text}"
        );
        assert!(text.ends_with("# EOF\n"), "{text}");
    }
}
