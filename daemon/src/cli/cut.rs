//! `foldmold cut PATTERN.json|MESH --device cameo[:SERIAL]|sim`: plan the tool paths and cut them, with a
//! progress bar; or `--dry-run --output job.gpgl --model cameo4` to write the exact bytes without a device.

use anyhow::{bail, Context};
use foldmold_core::pattern::Pattern;
use foldmold_core::plan::{KindPlan, Plan, PlanOptions};
use foldmold_core::settings::Settings;
use foldmold_drivers::gpgl::{self, encode, GpglOptions, Model};
use foldmold_drivers::sim::SimCutter;
use foldmold_drivers::{CutControl, CutJob, Cutter, Progress, ToolSettings};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The job Ctrl-C stops: the first press cancels it (the cutter finishes what it holds and parks), a second one
/// exits at once.
static RUNNING: Mutex<Option<CutControl>> = Mutex::new(None);

fn install_ctrl_c() {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    INSTALLED.call_once(|| {
        let result = ctrlc::set_handler(|| match RUNNING.lock().ok().and_then(|mut r| r.take()) {
            Some(control) => {
                eprintln!("\nstopping: the cutter finishes what it holds and parks (Ctrl-C again to quit at once)");
                control.cancel();
            }
            None => std::process::exit(130),
        });
        if let Err(e) = result {
            eprintln!("warning: Ctrl-C will not stop the cutter cleanly: {e}");
        }
    });
}

/// Arguments of `foldmold cut`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A pattern (`.json`, foldmold.pattern/1) or a mesh (`.obj`, `.stl`, `.ply`) to unfold first.
    pub input: PathBuf,
    /// The cutter: `cameo` (the first Silhouette on USB), `cameo:SERIAL`, `sim` (simulated) or `grbl:PORT`.
    #[arg(long, default_value = "cameo")]
    pub device: String,
    /// Material preset for the tool settings.
    #[arg(long)]
    pub material: Option<String>,
    /// Override one tool setting: `KIND.FIELD=VALUE`, KIND = draw|score|cut, FIELD = holder|speed|force|depth|
    /// passes|overcut (mm). Repeatable: `--set cut.force=30 --set score.speed=3`.
    #[arg(long = "set", value_name = "KIND.FIELD=VALUE")]
    pub set: Vec<String>,
    /// Dry-run, page, simulator and mesh options.
    #[command(flatten)]
    pub more: Box<More>,
}

/// The less common options of `foldmold cut`.
#[derive(clap::Args, Debug)]
pub struct More {
    /// Write the bytes the job would send to `--output` instead of cutting (needs no device).
    #[arg(long)]
    pub dry_run: bool,
    /// Where a dry run writes its GPGL bytes (further pages get `-page2`, `-page3`, ... in their name).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// The model for a dry run, as in gpgl.md's id table: cameo3, cameo4, cameo4-pro, cameo5, portrait3, ...
    #[arg(long)]
    pub model: Option<String>,
    /// Cut only this page (1-based); all pages in turn when absent.
    #[arg(long)]
    pub page: Option<usize>,
    /// Keep the pattern's path order (within draw → score → cut and holes first) instead of shortening travel.
    #[arg(long)]
    pub keep_order: bool,
    /// Simulator: how many times faster than real time it runs.
    #[arg(long, default_value_t = 20.0)]
    pub speedup: f64,
    /// Simulator: write a picture of what it cut (the last page) to this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Mesh input: the unfold settings as a JSON file (as for `foldmold unfold --settings`).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Mesh input: the sheet (cameo-12x12, cameo-12x24, a4, ... or WxH in mm).
    #[arg(long)]
    pub sheet: Option<String>,
    /// GRBL: the machine's `$30` (maximum S), for the dry run's power values [default: the `--grbl-settings`
    /// dump's $30, else 1000].
    #[arg(long)]
    pub s_max: Option<f64>,
    /// GRBL: the bed, `WxH` in mm, for the dry run's fit check [default: the `--grbl-settings` dump's
    /// $130 × $131, else none].
    #[arg(long, value_parser = parse_bed)]
    pub bed: Option<[f64; 2]>,
    /// GRBL dry run: the machine's settings as it answers `$$`, saved in a file: $30, the bed and the time
    /// estimate's rates ($110/$111), accelerations ($120/$121) and junction deviation ($11). Without it the
    /// estimate assumes 6000 mm/min, 500 mm/s² and 0.01 mm.
    #[arg(long, value_name = "FILE")]
    pub grbl_settings: Option<PathBuf>,
    /// GRBL: switch laser mode on (`$32=1`, written to the machine's EEPROM) when it is off, instead of refusing.
    #[arg(long)]
    pub enable_laser_mode: bool,
}

fn parse_bed(s: &str) -> Result<[f64; 2], String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("{s:?}: give the bed as WxH in mm, e.g. 400x300"))?;
    let n = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
    };
    match (n(w), n(h)) {
        (Some(w), Some(h)) => Ok([w, h]),
        _ => Err(format!("{s:?}: give the bed as WxH in mm, e.g. 400x300")),
    }
}

/// Tool settings of a material preset for one kind of machine.
fn material_tools(
    name: &str,
    machine: foldmold_core::material::Machine,
) -> anyhow::Result<[ToolSettings; 3]> {
    use foldmold_core::pattern::PathKind;
    let materials = foldmold_core::material::Materials::builtin();
    let m = materials.get(name)?;
    let one = |kind: PathKind| {
        let c = m.cutter_settings(machine, kind);
        ToolSettings {
            holder: c.holder,
            speed: c.speed,
            force: c.force,
            depth: c.depth,
            power_pct: c.power_pct,
            passes: c.passes,
            air_assist: c.air_assist,
        }
    };
    Ok([
        one(PathKind::Draw),
        one(PathKind::Score),
        one(PathKind::Cut),
    ])
}

/// The laser tools: the material's laser settings (chipboard unless `--material`), then `--set`.
fn laser_tools(args: &Args) -> anyhow::Result<Tools> {
    let name = args.material.as_deref().unwrap_or("chipboard");
    let mut tools = Tools {
        kinds: material_tools(name, foldmold_core::material::Machine::Laser)?,
        overcut_mm: [0.0, 0.0, 0.5],
    };
    for s in &args.set {
        tools.apply(s)?;
    }
    Ok(tools)
}

/// Cuts (or with `--dry-run` writes the G-code of) every page on a GRBL laser, one sheet at a time: before each
/// sheet after the first, `next_sheet` asks for it to be loaded (see [`wait_for_sheet`]).
fn cut_laser(
    args: &Args,
    spec: &str,
    next_sheet: &mut dyn FnMut(usize, usize) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let (port, baud) = super::grbl::parse_grbl_device(spec)?;
    let pattern = load_input(args)?;
    let tools = laser_tools(args)?;
    let options = tools.plan_options(!args.more.keep_order);
    let pages = pages(args, &pattern)?;
    if args.more.dry_run {
        let Some(output) = &args.more.output else {
            bail!("--dry-run needs --output FILE.gcode for the program");
        };
        let dump = match &args.more.grbl_settings {
            Some(path) => Some(super::grbl::read_settings_dump(path)?),
            None => None,
        };
        let s_max = args
            .more
            .s_max
            .or(dump.as_ref().and_then(|d| d.s_max()))
            .unwrap_or(1000.0);
        let bed = args.more.bed.or(dump.as_ref().and_then(|d| d.travel_xy()));
        let motion = dump
            .as_ref()
            .map_or_else(foldmold_drivers::grbl::Motion::default, |d| {
                foldmold_drivers::grbl::Motion::from_settings(d, 15).0
            });
        for (n, &page) in pages.iter().enumerate() {
            let job = tools.job(Plan::build(&pattern, page, &options));
            let out = if n == 0 {
                output.clone()
            } else {
                page_path(output, page + 1)
            };
            super::grbl::dry_run_grbl(&job, &out, s_max, bed, &motion)?;
        }
        return Ok(());
    }
    let sheets: Vec<super::grbl::Sheet> = pages
        .iter()
        .map(|&page| super::grbl::Sheet {
            page,
            job: tools.job(Plan::build(&pattern, page, &options)),
        })
        .collect();
    if args.more.grbl_settings.is_some() || args.more.s_max.is_some() {
        bail!("--grbl-settings and --s-max are for --dry-run; on a device FoldMold reads the machine's own settings");
    }
    super::grbl::cut_grbl_sheets(
        &sheets,
        pattern.pages,
        &port,
        baud,
        args.more.bed,
        args.more.enable_laser_mode,
        next_sheet,
    )
}

/// Where the job goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Device {
    /// A Silhouette on USB, optionally by serial (or `BUS-ADDRESS`).
    Cameo(Option<String>),
    /// The simulator.
    Sim,
    /// A GRBL laser on a serial port.
    Grbl(String),
}

/// Parses `--device`.
pub fn parse_device(text: &str) -> anyhow::Result<Device> {
    let (kind, rest) = match text.split_once(':') {
        Some((k, r)) => (k, Some(r)),
        None => (text, None),
    };
    match (kind, rest) {
        ("cameo", None) => Ok(Device::Cameo(None)),
        ("cameo", Some(s)) if !s.is_empty() => Ok(Device::Cameo(Some(s.to_string()))),
        ("sim", None) => Ok(Device::Sim),
        ("grbl", Some(p)) if !p.is_empty() => Ok(Device::Grbl(p.to_string())),
        _ => bail!(
            "--device {text:?}: use cameo, cameo:SERIAL, sim or grbl:PORT (see `foldmold devices`)"
        ),
    }
}

/// The tool settings of the three kinds, and the planner's passes and overcut.
#[derive(Debug, Clone, PartialEq)]
pub struct Tools {
    /// Draw, score and cut settings.
    pub kinds: [ToolSettings; 3],
    /// Overcut of closed paths per kind, mm.
    pub overcut_mm: [f64; 3],
}

impl Tools {
    /// The defaults for a model's family.
    pub fn defaults(model: &Model) -> Tools {
        Tools {
            kinds: encode::default_settings(model),
            overcut_mm: [0.0, 0.0, 0.5],
        }
    }

    /// Applies one `KIND.FIELD=VALUE` override.
    pub fn apply(&mut self, spec: &str) -> anyhow::Result<()> {
        let err = || {
            anyhow::anyhow!(
                "--set {spec:?}: write KIND.FIELD=VALUE with KIND draw, score or cut and FIELD holder, speed, \
                 force, depth, passes or overcut, e.g. --set cut.force=30"
            )
        };
        let (key, value) = spec.split_once('=').ok_or_else(err)?;
        let (kind, field) = key.trim().split_once('.').ok_or_else(err)?;
        let i = match kind {
            "draw" => 0,
            "score" => 1,
            "cut" => 2,
            _ => return Err(err()),
        };
        let value = value.trim();
        let whole = || -> anyhow::Result<u32> {
            value
                .parse()
                .map_err(|_| anyhow::anyhow!("--set {key}={value}: {field} must be a whole number"))
        };
        let number = || -> anyhow::Result<f64> {
            match value.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => bail!("--set {key}={value}: {field} must be a number"),
            }
        };
        let t = &mut self.kinds[i];
        match field {
            "holder" => t.holder = whole()?,
            "speed" => t.speed = number()?,
            "force" => t.force = Some(whole()?),
            "depth" => {
                t.depth = if value == "none" {
                    None
                } else {
                    Some(whole()?)
                }
            }
            "passes" => {
                t.passes = whole()?;
                if !(1..=8).contains(&t.passes) {
                    bail!("--set {key}={value}: passes must be 1–8");
                }
            }
            "overcut" => {
                let v = number()?;
                if !(0.0..=5.0).contains(&v) {
                    bail!("--set {key}={value}: overcut is 0–5 mm");
                }
                self.overcut_mm[i] = v;
            }
            _ => return Err(err()),
        }
        Ok(())
    }

    /// Plan options from these settings.
    pub fn plan_options(&self, optimize: bool) -> PlanOptions {
        let k = |i: usize| KindPlan {
            passes: self.kinds[i].passes.max(1),
            overcut_mm: self.overcut_mm[i],
        };
        PlanOptions {
            draw: k(0),
            score: k(1),
            cut: k(2),
            optimize,
        }
    }

    /// The job for one plan.
    pub fn job(&self, plan: Plan) -> CutJob {
        let [draw, score, cut] = self.kinds.clone();
        CutJob {
            plan,
            draw,
            score,
            cut,
        }
    }
}

/// Reads a pattern, or unfolds a mesh into one.
pub fn load_input(args: &Args) -> anyhow::Result<Pattern> {
    let path = &args.input;
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext == "json" {
        let text = String::from_utf8(bytes)
            .with_context(|| format!("{} is not UTF-8 text", path.display()))?;
        return Pattern::from_json(&text).with_context(|| format!("in {}", path.display()));
    }
    let mut settings = match &args.more.settings {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Settings::from_json(&text).with_context(|| format!("in {}", p.display()))?
        }
        None => Settings::default(),
    };
    if let Some(sheet) = &args.more.sheet {
        settings.sheet = sheet.clone();
    }
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("mesh");
    let generated = foldmold_core::generate(name, &bytes, &settings)
        .with_context(|| format!("unfolding {}", path.display()))?;
    for w in &generated.pattern.warnings {
        eprintln!("warning: {}: {}", w.code, w.message);
    }
    Ok(generated.pattern)
}

/// The pages to cut, 0-based.
fn pages(args: &Args, pattern: &Pattern) -> anyhow::Result<Vec<usize>> {
    match args.more.page {
        Some(p) if p >= 1 && p <= pattern.pages => Ok(vec![p - 1]),
        Some(p) => bail!("--page {p}: the pattern has pages 1–{}", pattern.pages),
        None => Ok((0..pattern.pages).collect()),
    }
}

/// Runs `foldmold cut`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let device = parse_device(&args.device)?;
    if let Device::Grbl(port) = &device {
        return cut_laser(&args, &format!("grbl:{port}"), &mut wait_for_sheet);
    }
    if args.more.dry_run {
        return dry_run(&args);
    }
    if args.more.output.is_some() || args.more.model.is_some() {
        bail!("--output and --model are for --dry-run; a real cutter says its model itself");
    }
    match device {
        Device::Grbl(port) => cut_laser(&args, &format!("grbl:{port}"), &mut wait_for_sheet),
        Device::Sim => cut_sim(&args),
        Device::Cameo(serial) => cut_cameo(&args, serial.as_deref()),
    }
}

fn model_arg(args: &Args) -> anyhow::Result<&'static Model> {
    let name = args.more.model.as_deref().unwrap_or("cameo4");
    gpgl::by_name(name).ok_or_else(|| {
        anyhow::anyhow!(
            "--model {name:?} is not a Silhouette model FoldMold knows: use one of {}",
            gpgl::model::names().join(", ")
        )
    })
}

fn tools_for(args: &Args, model: &Model) -> anyhow::Result<Tools> {
    let mut tools = Tools::defaults(model);
    if let Some(name) = &args.material {
        // The material's Cameo settings, kept inside the model's ranges.
        let kinds = material_tools(name, foldmold_core::material::Machine::Cameo)?;
        for (t, m) in tools.kinds.iter_mut().zip(kinds) {
            t.speed = m.speed.min(model.max_speed as f64);
            t.force = m.force;
            t.depth = m.depth.or(t.depth);
            t.passes = m.passes;
        }
    }
    for s in &args.set {
        tools.apply(s)?;
    }
    Ok(tools)
}

fn summary(plan: &Plan, pattern: &Pattern, options: &PlanOptions, job: &CutJob, pages: usize) {
    let down = plan.down_length_mm();
    let naive = Plan::build(
        pattern,
        plan.page,
        &PlanOptions {
            optimize: false,
            ..options.clone()
        },
    )
    .travel_mm();
    let secs = plan.estimate_s(&gpgl::estimate_speeds(job));
    eprintln!(
        "page {}/{}: {} strokes; draw {:.0} mm, score {:.0} mm, cut {:.0} mm; travel {:.0} mm (pattern order {:.0} mm); about {}",
        plan.page + 1,
        pages,
        plan.stroke_count(),
        down[0],
        down[1],
        down[2],
        plan.travel_mm(),
        naive,
        duration(secs)
    );
}

fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 60 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{s} s")
    }
}

fn dry_run(args: &Args) -> anyhow::Result<()> {
    let Some(output) = &args.more.output else {
        bail!("--dry-run needs --output FILE.gpgl for the bytes");
    };
    let model = model_arg(args)?;
    let pattern = load_input(args)?;
    let tools = tools_for(args, model)?;
    let options = tools.plan_options(!args.more.keep_order);
    let pages = pages(args, &pattern)?;
    for (n, &page) in pages.iter().enumerate() {
        let plan = Plan::build(&pattern, page, &options);
        let job = tools.job(plan);
        summary(&job.plan, &pattern, &options, &job, pattern.pages);
        let bytes = gpgl::encode(model, &job)?.to_bytes();
        let path = if n == 0 {
            output.clone()
        } else {
            page_path(output, page + 1)
        };
        std::fs::write(&path, &bytes).with_context(|| format!("writing {}", path.display()))?;
        eprintln!(
            "wrote {} ({} bytes of GPGL for the {})",
            path.display(),
            bytes.len(),
            model.display
        );
    }
    Ok(())
}

fn page_path(output: &Path, page: usize) -> PathBuf {
    let stem = output.file_stem().and_then(|s| s.to_str()).unwrap_or("job");
    let name = match output.extension().and_then(|e| e.to_str()) {
        Some(ext) => format!("{stem}-page{page}.{ext}"),
        None => format!("{stem}-page{page}"),
    };
    output.with_file_name(name)
}

fn bar() -> ProgressBar {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

fn show(bar: &ProgressBar, p: &Progress) {
    bar.set_position((p.fraction * 1000.0).round() as u64);
    let state = if p.paused { " (paused)" } else { "" };
    bar.set_message(format!(
        "{}/{} strokes, {} KB sent, {} left{state}",
        p.strokes_done,
        p.strokes_total,
        p.bytes_sent / 1024,
        duration(p.seconds_left)
    ));
}

/// Asks the person at the terminal to load the next sheet (`page` is 0-based) and waits for Enter.
fn wait_for_sheet(page: usize, pages: usize) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let stdin = std::io::stdin();
    let terminal = stdin.is_terminal();
    ask_for_sheet(&mut stdin.lock(), terminal, page, pages)
}

/// Asks for sheet `page` (0-based) on `input`. Without a terminal nobody can be asked, and going on would cut
/// the next sheet onto the one already cut: that is refused, saying how to go on.
fn ask_for_sheet(
    input: &mut dyn BufRead,
    terminal: bool,
    page: usize,
    pages: usize,
) -> anyhow::Result<()> {
    let refusal = |why: &str| {
        anyhow::anyhow!(
            "sheet {n} of {pages} needs a fresh sheet on the bed and {why}, so FoldMold does not go on unasked: \
             load sheet {n} and run again with --page {n} (one sheet at a time)",
            n = page + 1
        )
    };
    if !terminal {
        return Err(refusal("standard input is not a terminal to ask at"));
    }
    eprintln!(
        "Load sheet {} of {pages} and press Enter (Ctrl-C to stop).",
        page + 1
    );
    let mut line = String::new();
    let n = input.read_line(&mut line).context("reading the answer")?;
    if n == 0 {
        return Err(refusal("no answer came (standard input is closed)"));
    }
    Ok(())
}

fn cut_pages(
    args: &Args,
    pattern: &Pattern,
    tools: &Tools,
    cutter: &mut dyn Cutter,
    ask_for_sheets: bool,
) -> anyhow::Result<()> {
    let options = tools.plan_options(!args.more.keep_order);
    let pages = pages(args, pattern)?;
    for (n, &page) in pages.iter().enumerate() {
        if n > 0 && ask_for_sheets {
            wait_for_sheet(page, pattern.pages)?;
        }
        let job = tools.job(Plan::build(pattern, page, &options));
        summary(&job.plan, pattern, &options, &job, pattern.pages);
        let bar = bar();
        let control = CutControl::new();
        install_ctrl_c();
        if let Ok(mut r) = RUNNING.lock() {
            *r = Some(control.clone());
        }
        let result = cutter.run(&job, &control, &mut |p| show(&bar, p));
        if let Ok(mut r) = RUNNING.lock() {
            *r = None;
        }
        bar.finish_and_clear();
        let report =
            result.with_context(|| format!("cutting page {} on {}", page + 1, cutter.info().id))?;
        eprintln!(
            "page {} done: {} strokes, {} bytes, {}",
            page + 1,
            report.strokes,
            report.bytes_sent,
            duration(report.seconds)
        );
    }
    Ok(())
}

fn cut_sim(args: &Args) -> anyhow::Result<()> {
    let pattern = load_input(args)?;
    // The simulator takes any settings; start from a Cameo 4's.
    let model = model_arg(args)?;
    let tools = tools_for(args, model)?;
    let mut sim = SimCutter::new(args.more.speedup);
    cut_pages(args, &pattern, &tools, &mut sim, false)?;
    if let Some(png) = &args.more.png {
        let cut = sim.last_cut().context("the simulator cut nothing")?;
        let bytes = cut.render_png(4.0)?;
        std::fs::write(png, bytes).with_context(|| format!("writing {}", png.display()))?;
        eprintln!("wrote {}", png.display());
    }
    Ok(())
}

fn cut_cameo(args: &Args, serial: Option<&str>) -> anyhow::Result<()> {
    let pattern = load_input(args)?;
    let mut cutter = foldmold_drivers::usb::cameo_cutter(serial, GpglOptions::default())?;
    let model = cutter.model();
    eprintln!("cutting on the {} ({})", model.display, cutter.info().id);
    let tools = tools_for(args, model)?;
    cut_pages(args, &pattern, &tools, &mut cutter, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_parse() {
        assert_eq!(parse_device("cameo").unwrap(), Device::Cameo(None));
        assert_eq!(
            parse_device("cameo:51053P").unwrap(),
            Device::Cameo(Some("51053P".into()))
        );
        assert_eq!(parse_device("sim").unwrap(), Device::Sim);
        assert_eq!(
            parse_device("grbl:/dev/ttyUSB0").unwrap(),
            Device::Grbl("/dev/ttyUSB0".into())
        );
        assert!(parse_device("cameo:").is_err());
        assert!(parse_device("plotter").is_err());
    }

    #[test]
    fn set_overrides_one_field_of_one_kind() {
        let c4 = gpgl::by_name("cameo4").unwrap();
        let mut t = Tools::defaults(c4);
        t.apply("cut.force=30").unwrap();
        t.apply("score.speed=3").unwrap();
        t.apply("cut.passes=2").unwrap();
        t.apply("cut.overcut=1.5").unwrap();
        assert_eq!(t.kinds[2].force, Some(30));
        assert_eq!(t.kinds[1].speed, 3.0);
        let o = t.plan_options(true);
        assert_eq!(
            (o.cut.passes, o.cut.overcut_mm, o.score.passes),
            (2, 1.5, 1)
        );
        assert!(t
            .apply("cut.force=hard")
            .unwrap_err()
            .to_string()
            .contains("whole number"));
        assert!(t.apply("knife.force=3").is_err());
        assert!(t.apply("cut.colour=3").is_err());
        assert!(t.apply("cut.passes=9").is_err());
    }

    fn square_pattern() -> String {
        square_pattern_pages(1)
    }

    /// A pattern with one 10 mm square on each of `pages` pages.
    fn square_pattern_pages(pages: usize) -> String {
        use foldmold_core::pattern::*;
        let p = Pattern {
            schema: SCHEMA.into(),
            units: "mm".into(),
            mesh: MeshInfo {
                file: "t".into(),
                vertices: 0,
                faces: 0,
                scale: 1.0,
                offset: 0.0,
                simplified_from: None,
                deviation: None,
            },
            sheet: SheetInfo {
                name: "custom".into(),
                width: 200.0,
                height: 200.0,
                margin: 5.0,
            },
            material: MaterialInfo {
                name: "card".into(),
                thickness: 0.3,
            },
            pages,
            pieces: vec![],
            paths: (0..pages)
                .map(|page| Path {
                    page,
                    kind: PathKind::Cut,
                    piece: Some("A".into()),
                    closed: true,
                    points: vec![[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]],
                })
                .collect(),
            warnings: vec![],
        };
        p.to_json()
    }

    fn laser_args(input: PathBuf, port: &str) -> Args {
        let mut a = args(input, PathBuf::new(), "cameo4", &[]);
        a.device = format!("grbl:{port}");
        a.more.dry_run = false;
        a.more.output = None;
        a.more.model = None;
        a
    }

    fn fast_laser() -> foldmold_drivers::mock::grbl::MockGrbl {
        foldmold_drivers::mock::grbl::MockGrbl::pty(foldmold_drivers::mock::grbl::MockConfig {
            motion_speedup: 500.0,
            ..Default::default()
        })
        .unwrap()
    }

    #[test]
    fn a_laser_cuts_one_sheet_and_waits_to_be_told_the_next_is_loaded() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("p.json");
        std::fs::write(&input, square_pattern_pages(2)).unwrap();
        let mock = fast_laser();
        let port = mock.port_name().unwrap().to_string();
        let mut asked = Vec::new();
        let mut lines_when_asked = 0;
        let mut burns_when_asked = 0;
        cut_laser(
            &laser_args(input, &port),
            &format!("grbl:{port}"),
            &mut |page, pages| {
                asked.push((page, pages));
                lines_when_asked = mock.lines_received();
                assert!(mock.wait_still(std::time::Duration::from_secs(5)));
                burns_when_asked = mock.burns().len();
                assert_eq!(mock.burn_paths().len(), 1, "only sheet 1 is cut when asked");
                ask_for_sheet(&mut "\n".as_bytes(), true, page, pages)
            },
        )
        .unwrap();
        assert_eq!(asked, vec![(1, 2)]);
        assert!(lines_when_asked > 5);
        assert_eq!(
            mock.lines_received(),
            2 * lines_when_asked,
            "sheet 2 streamed after the answer"
        );
        // The same square again, at the same place: twice the burns.
        assert!(burns_when_asked >= 4);
        assert_eq!(mock.burns().len(), 2 * burns_when_asked);
    }

    #[test]
    fn without_a_terminal_a_laser_stops_after_one_sheet_and_says_how_to_go_on() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("p.json");
        std::fs::write(&input, square_pattern_pages(3)).unwrap();
        let mock = fast_laser();
        let port = mock.port_name().unwrap().to_string();
        let e = cut_laser(
            &laser_args(input, &port),
            &format!("grbl:{port}"),
            &mut |page, pages| ask_for_sheet(&mut "\n".as_bytes(), false, page, pages),
        )
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("sheet 2 of 3")
                && msg.contains("--page 2")
                && msg.contains("not a terminal"),
            "{msg}"
        );
        assert!(mock.wait_still(std::time::Duration::from_secs(5)));
        assert_eq!(mock.burn_paths().len(), 1, "nothing of sheet 2 was cut");
    }

    #[test]
    fn a_grbl_dry_run_takes_s_max_and_the_bed_from_a_saved_settings_dump() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("p.json");
        std::fs::write(&input, square_pattern()).unwrap();
        let dump = dir.path().join("settings.txt");
        let run_with = |settings: &str| {
            std::fs::write(&dump, settings).unwrap();
            let out = dir.path().join("job.gcode");
            let mut a = args(input.clone(), out.clone(), "cameo4", &[]);
            a.device = "grbl:/dev/null".into();
            a.more.model = None;
            a.more.grbl_settings = Some(dump.clone());
            run(a).map(|()| std::fs::read_to_string(&out).unwrap())
        };
        let machine =
            "$11=0.010\n$30=255\n$110=6000.000\n$111=6000.000\n$120=200.000\n$121=200.000\n";
        // The square lies 180–190 mm up the sheet: beyond a 100 × 100 mm bed.
        let e = run_with(&format!("{machine}$130=100.000\n$131=100.000\nok\n")).unwrap_err();
        assert!(format!("{e:#}").contains("100 × 100"), "{e:#}");
        let text = run_with(&format!("{machine}$130=400.000\n$131=300.000\nok\n")).unwrap();
        // chipboard's laser cut power in % of $30 = 255.
        let cut = foldmold_core::material::Materials::builtin()
            .get("chipboard")
            .unwrap()
            .cutter_settings(
                foldmold_core::material::Machine::Laser,
                foldmold_core::pattern::PathKind::Cut,
            )
            .power_pct
            .unwrap();
        let s =
            foldmold_drivers::grbl::gcode::num(foldmold_drivers::grbl::gcode::s_value(cut, 255.0));
        assert!(text.contains(&format!(" S{s}\n")), "S{s}: {text}");
        let e = run_with("Grbl 1.1h\nok\n").unwrap_err();
        assert!(format!("{e:#}").contains("no `$n=value` lines"), "{e:#}");
    }

    #[test]
    fn a_closed_standard_input_is_no_answer() {
        let e = ask_for_sheet(&mut "".as_bytes(), true, 1, 2).unwrap_err();
        assert!(e.to_string().contains("--page 2"), "{e}");
        assert!(ask_for_sheet(&mut "\n".as_bytes(), true, 1, 2).is_ok());
    }

    fn args(input: PathBuf, output: PathBuf, model: &str, set: &[&str]) -> Args {
        Args {
            input,
            device: "cameo".into(),
            material: None,
            set: set.iter().map(|s| s.to_string()).collect(),
            more: Box::new(More {
                dry_run: true,
                output: Some(output),
                model: Some(model.into()),
                page: None,
                keep_order: false,
                speedup: 1.0,
                png: None,
                settings: None,
                sheet: None,
                s_max: None,
                bed: None,
                grbl_settings: None,
                enable_laser_mode: false,
            }),
        }
    }

    #[test]
    fn a_grbl_dry_run_writes_gcode_with_the_materials_laser_power() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("p.json");
        std::fs::write(&input, square_pattern()).unwrap();
        let out = dir.path().join("job.gcode");
        let mut a = args(input, out.clone(), "cameo4", &[]);
        a.device = "grbl:/dev/null".into();
        a.material = Some("cardboard".into());
        a.more.model = None;
        run(a).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.starts_with("G21"), "{text}");
        assert!(text.lines().all(|l| l.len() <= 79 && !l.contains('(')));
        assert!(
            text.contains("M4") && text.trim_end().ends_with("S0"),
            "{text}"
        );
    }

    #[test]
    fn dry_run_writes_the_exact_gpgl_for_the_model() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("p.json");
        std::fs::write(&input, square_pattern()).unwrap();
        let out = dir.path().join("job.gpgl");
        run(args(
            input.clone(),
            out.clone(),
            "cameo3",
            &["cut.force=25", "cut.overcut=0"],
        ))
        .unwrap();
        let text = String::from_utf8(std::fs::read(&out).unwrap()).unwrap();
        let cmds: Vec<&str> = text
            .trim_start_matches("\u{1b}\u{4}")
            .split('\u{3}')
            .collect();
        assert_eq!(
            cmds[..6],
            ["TG1", "FN0", "TB50,0", "\\0,0", "Z4000,4000", "J1"]
        );
        assert!(cmds.contains(&"FX25,1"));
        // The square from its corner nearest the origin, 20 units per mm, y first, closed, then the end.
        let data: Vec<&str> = cmds
            .iter()
            .copied()
            .filter(|c| c.starts_with('M') || c.starts_with('D'))
            .collect();
        assert_eq!(
            data,
            ["M200,200", "D200,400", "D400,400", "D400,200", "D200,200", "M0,0"]
        );
        assert_eq!(
            cmds[cmds.len() - 6..],
            ["\\0,0", "M0,0", "J0", "FN0", "TB50,0", ""]
        );
        // A speed the Cameo 3 does not have fails before anything is written.
        let out2 = dir.path().join("no.gpgl");
        let err = run(args(input, out2.clone(), "cameo3", &["cut.speed=20"])).unwrap_err();
        assert!(err.to_string().contains("cut.speed = 20"), "{err}");
        assert!(!out2.exists());
    }
}
