//! `/submit`: upload a mesh, pick the sheet, material, joint and ribs; the job is queued for its pattern and the
//! browser goes to the job's page, which shows each sheet and the warnings once the pattern is made.

use super::page::{html_response, Page, PageError, Section};
use super::session::{SameOrigin, Viewer};
use crate::api::{upload, State};
use crate::error::Error;
use crate::model::Person;
use axum::extract::{FromRequest, Multipart, Request};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use foldmold_core::material::Materials;
use foldmold_core::settings::{Settings, SHEET_PRESETS};
use maud::{html, Markup};
use serde_json::json;

/// The joints a maker can pick (the core's names).
const JOINTS: [(&str, &str); 5] = [
    ("glue_tab", "Glue tabs"),
    ("sawtooth", "Sawtooth (interlocking teeth)"),
    ("pin", "Pins and slots"),
    ("plain", "Plain (no feature, tape it)"),
    ("auto", "Automatic (by edge length)"),
];

/// The detail choices: the settings' `detail` values and what they mean to a maker.
const DETAILS: [(&str, &str); 4] = [
    (
        "standard",
        "Standard: within 1 % of the model's size (fewer pieces)",
    ),
    ("fine", "Fine: within 0.5 % (more pieces)"),
    ("coarse", "Coarse: within 2 % (fewest pieces)"),
    (
        "as_modelled",
        "As modelled: every face of the file (many pieces on a scan)",
    ),
];

/// What the form holds, kept to show it again after an error.
#[derive(Debug, Clone)]
struct Choices {
    sheet: String,
    material: String,
    joint: String,
    ribs: [String; 3],
    fit_size: String,
    detail: String,
    /// The job whose upload is kept when no new file is chosen ("edit and resubmit"), and its mesh's name.
    from_job: String,
    from_file: String,
}

impl Default for Choices {
    fn default() -> Self {
        let d = Settings::default();
        Choices {
            sheet: d.sheet,
            material: d.material,
            joint: d.joint,
            ribs: d.ribs.map(|n| n.to_string()),
            fit_size: String::new(),
            detail: d.detail.as_str().to_string(),
            from_job: String::new(),
            from_file: String::new(),
        }
    }
}

/// The label a field has on the form, for an error about it (never the API's field name).
fn field_label(field: &str) -> &str {
    match field {
        "fit_size" => "Fit to size (mm)",
        "mesh" => "Mesh file",
        "sheet" => "Sheet",
        "material" => "Material",
        "joint" => "Joints",
        "ribs" => "Support ribs",
        "detail" | "max_deviation" => "Detail",
        "" | "form" => "the form",
        _ => "the settings",
    }
}

fn form(choices: &Choices, error: Option<(&str, &str)>) -> Markup {
    let materials = Materials::builtin();
    let field_error = |name: &str| {
        error
            .filter(|(f, _)| *f == name)
            .map(|(_, m)| m.to_string())
    };
    let invalid = |name: &str| field_error(name).map(|_| "true");
    html! {
        h1 { "Submit a mold" }
        p.lede { "Upload a mesh and choose how to unfold it. The pattern is made in the background; the job's page shows each sheet and any warnings before an operator cuts it." }
        @if let Some((field, message)) = error {
            div.alert.error role="alert" id="submit-error" { strong { "Not submitted: " (field_label(field)) } (super::job::form_words(message)) }
        }
        form.card.stack method="post" action="/submit" enctype="multipart/form-data" {
            div.field {
                label for="mesh" { "Mesh file" }
                @if choices.from_job.is_empty() {
                    input #mesh type="file" name="mesh" required accept=".obj,.stl,.ply" aria-describedby="mesh-hint" aria-invalid=[invalid("mesh")];
                    span.hint #mesh-hint { "OBJ, STL or PLY. Units are millimetres." }
                } @else {
                    input type="hidden" name="from_job" value=(choices.from_job);
                    input #mesh type="file" name="mesh" accept=".obj,.stl,.ply" aria-describedby="mesh-hint" aria-invalid=[invalid("mesh")];
                    span.hint #mesh-hint data-kept=(choices.from_file) { "Leave empty to keep " strong { (choices.from_file) } " from job " (choices.from_job) ", or choose another file. Units are millimetres." }
                }
            }
            div.grid-form {
                div.field {
                    label for="sheet" { "Sheet" }
                    select #sheet name="sheet" aria-invalid=[invalid("sheet")] {
                        @for (name, w, h) in SHEET_PRESETS {
                            option value=(name) selected[choices.sheet == name] { (super::sheets::sheet_label(name)) " (" (w) " × " (h) " mm)" }
                        }
                    }
                }
                div.field {
                    label for="material" { "Material" }
                    select #material name="material" aria-invalid=[invalid("material")] {
                        @for m in materials.iter() {
                            option value=(m.name) selected[choices.material == m.name] { (m.name) " — " (m.thickness) " mm" }
                        }
                    }
                }
                div.field {
                    label for="joint" { "Joints" }
                    select #joint name="joint" aria-invalid=[invalid("joint")] {
                        @for (value, label) in JOINTS {
                            option value=(value) selected[choices.joint == value] { (label) }
                        }
                    }
                }
                div.field {
                    label for="fit_size" { "Fit to size (mm)" }
                    input #fit_size type="number" name="fit_size" min="1" max="10000" step="any" inputmode="decimal"
                        value=(choices.fit_size) aria-describedby="fit-hint" aria-invalid=[invalid("fit_size")];
                    span.hint #fit-hint { "Largest dimension; leave empty to keep the mesh's size." }
                }
                div.field {
                    label for="detail" { "Detail" }
                    select #detail name="detail" aria-describedby="detail-hint" aria-invalid=[invalid("detail")] {
                        @for (value, label) in DETAILS {
                            option value=(value) selected[choices.detail == value] { (label) }
                        }
                    }
                    span.hint #detail-hint { "How closely the paper follows a fine scan or sculpt; coarse models are kept as they are." }
                }
            }
            fieldset {
                legend { "Support ribs (how many along each axis; 0 for none)" }
                div.grid-form {
                    @for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                        div.field {
                            label for={ "ribs_" (axis) } { "Along " (axis.to_uppercase()) }
                            input id={ "ribs_" (axis) } type="number" name={ "ribs_" (axis) } min="0" max=(MAX_RIBS) step="1"
                                inputmode="numeric" value=(choices.ribs[i]) aria-invalid=[invalid("ribs")];
                        }
                    }
                }
            }
            div.actions { button type="submit" { "Submit the mold" } }
        }
    }
}

fn page(viewer: &Person, choices: &Choices, error: Option<(&str, &str)>) -> Markup {
    Page {
        title: "Submit a mold".into(),
        viewer: Some(viewer),
        section: Section::Submit,
        after: None,
        body: form(choices, error),
    }
    .render()
}

/// The form; `?from=ID` fills it with job ID's settings and keeps its upload ("edit and resubmit").
pub async fn show(
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    axum::extract::Query(q): axum::extract::Query<std::collections::BTreeMap<String, String>>,
) -> Result<Response, PageError> {
    let mut choices = Choices::default();
    if let Some(from) = q.get("from") {
        let job = kept_job(&app, &viewer.0, from).await?;
        fill_from(&mut choices, &job);
    }
    Ok(html_response(
        StatusCode::OK,
        page(&viewer.0, &choices, None),
    ))
}

/// The job whose upload a resubmission keeps: the viewer's own (or any, for an operator), with a mesh.
async fn kept_job(app: &State, person: &Person, id: &str) -> Result<crate::model::Job, Error> {
    let job = app.job(super::job::job_id(id)?).await?;
    if job.owner != person.name {
        crate::app::require(
            person,
            crate::model::Role::Operator,
            "resubmit someone else's mesh",
        )?;
    }
    if job.mesh.is_none() {
        return Err(Error::Conflict(format!(
            "job {} was submitted as a pattern, not a mesh: there is no mesh to resubmit",
            job.id
        )));
    }
    Ok(job)
}

fn fill_from(choices: &mut Choices, job: &crate::model::Job) {
    let text = |k: &str| {
        job.settings
            .get(k)
            .and_then(|v| v.as_str())
            .map(str::to_string)
    };
    if let Some(v) = text("sheet") {
        choices.sheet = v;
    }
    if let Some(v) = text("material") {
        choices.material = v;
    }
    if let Some(v) = text("joint") {
        choices.joint = v;
    }
    if let Some(a) = job.settings.get("ribs").and_then(|v| v.as_array()) {
        for (i, n) in a.iter().take(3).enumerate() {
            choices.ribs[i] = n.to_string();
        }
    }
    if let Some(f) = job.settings.get("fit_size").and_then(|v| v.as_f64()) {
        choices.fit_size = f.to_string();
    }
    if let Some(v) = text("detail") {
        choices.detail = v;
    }
    choices.from_job = job.id.to_string();
    choices.from_file = job
        .mesh
        .as_ref()
        .map(|m| m.file.clone())
        .unwrap_or_default();
}

/// The most ribs along one axis, as the API's settings allow.
const MAX_RIBS: u32 = 20;

fn parse_ribs(ribs: &[String; 3]) -> Result<[u32; 3], Error> {
    let mut out = [0u32; 3];
    for (i, text) in ribs.iter().enumerate() {
        let t = text.trim();
        out[i] = if t.is_empty() {
            0
        } else {
            t.parse::<u32>()
                .ok()
                .filter(|n| *n <= MAX_RIBS)
                .ok_or_else(|| {
                    Error::invalid(
                        "ribs",
                        format!("{t:?} is not a number of ribs from 0 to {MAX_RIBS}"),
                    )
                })?
        };
    }
    Ok(out)
}

/// Reads the form, checks the settings, stores the mesh and queues the job; then the job's page.
pub async fn submit(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    request: Request,
) -> Result<Response, PageError> {
    let person = viewer.0;
    let mut choices = Choices::default();
    match take(&app, &person, request, &mut choices).await {
        Ok(id) => Ok(Redirect::to(&format!("/jobs/{id}")).into_response()),
        Err(e) => {
            let (status, _) = e.status();
            if status.is_server_error() || status == StatusCode::FORBIDDEN {
                return Err(e.into());
            }
            let field = match &e {
                Error::Invalid { field, .. } => field.clone(),
                Error::TooLarge(_) => "mesh".into(),
                _ => "form".into(),
            };
            let message = e.to_string();
            Ok(html_response(
                status,
                page(&person, &choices, Some((&field, &message))),
            ))
        }
    }
}

async fn take(
    app: &State,
    person: &Person,
    request: Request,
    choices: &mut Choices,
) -> Result<i64, Error> {
    let limit = app.config.limits.upload_bytes_of(&person.name);
    let too_large = || {
        Error::TooLarge(format!(
            "the mesh is larger than {} MiB, the limit for {}; simplify or decimate it",
            limit >> 20,
            person.name
        ))
    };
    // Over the job limit (or declared too large), the upload is read and dropped unstored, then refused, as
    // the API does: a browser still sending would otherwise see a broken connection instead of the page.
    let request = upload::admit(app, person, request, limit, too_large).await?;
    let mut multipart = Multipart::from_request(request, app)
        .await
        .map_err(|e| Error::BadRequest(e.body_text()))?;
    let form = read_form(&mut multipart, limit, &too_large, choices).await;
    if form.is_err() {
        // Let the browser finish sending, so it shows the answer.
        upload::drain_parts(&mut multipart).await;
    }
    let mesh = form?;
    let ribs = parse_ribs(&choices.ribs)?;
    let mut settings = json!({
        "sheet": choices.sheet,
        "material": choices.material,
        "joint": choices.joint,
        "ribs": ribs,
        "detail": choices.detail,
    });
    if !choices.fit_size.is_empty() {
        // `NaN` and `inf` parse as numbers; they are not sizes (and NaN would be dropped on the way to JSON).
        let size: f64 = choices
            .fit_size
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| {
                Error::invalid(
                    "fit_size",
                    format!("{:?} is not a size in mm", choices.fit_size),
                )
            })?;
        settings["fit_size"] = json!(size);
    }
    let settings = Settings::from_json(&settings.to_string())
        .map_err(|e| Error::invalid(&e.field, e.to_string()))?;
    let mesh = match mesh {
        Some((file, bytes)) if !file.is_empty() || !bytes.is_empty() => Some((file, bytes)),
        _ if !choices.from_job.is_empty() => {
            // Edit and resubmit: the earlier job's upload, as it was stored.
            let job = kept_job(app, person, &choices.from_job).await?;
            let m = job
                .mesh
                .clone()
                .ok_or_else(|| Error::invalid("mesh", "choose a mesh file"))?;
            // From this daemon's files, else (a shared store) the store's: any daemon of the workshop can.
            let bytes = app.upload_bytes(&m.sha256).await.map_err(|_| {
                Error::invalid(
                    "mesh",
                    format!(
                        "the upload of job {} is no longer stored: choose the file again",
                        job.id
                    ),
                )
            })?;
            choices.from_file = m.file.clone();
            Some((m.file, bytes))
        }
        other => other,
    };
    let (file, bytes) = mesh
        .ok_or_else(|| Error::invalid("mesh", "choose a mesh file (OBJ, STL or PLY) to upload"))?;
    if file.is_empty() || bytes.is_empty() {
        return Err(Error::invalid(
            "mesh",
            "choose a mesh file (OBJ, STL or PLY) to upload",
        ));
    }
    let ext = file
        .rsplit_once('.')
        .map(|(_, e)| e.to_ascii_lowercase())
        .unwrap_or_default();
    if !["obj", "stl", "ply"].contains(&ext.as_str()) {
        return Err(Error::invalid(
            "mesh",
            format!("{file:?} is not an OBJ, STL or PLY file (by its extension)"),
        ));
    }
    let job = app.submit_mesh(person, file, bytes, &settings).await?;
    Ok(job.id)
}

/// Reads the form's fields into `choices` and its mesh part, within the person's upload `limit`.
async fn read_form(
    multipart: &mut Multipart,
    limit: u64,
    too_large: &(dyn Fn() -> Error + Sync),
    choices: &mut Choices,
) -> Result<Option<(String, Vec<u8>)>, Error> {
    let mut mesh: Option<(String, Vec<u8>)> = None;
    loop {
        let field = match multipart.next_field().await {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => return Err(too_large()),
            Err(e) => {
                return Err(Error::BadRequest(format!(
                    "the form is broken: {}",
                    e.body_text()
                )))
            }
        };
        let name = field.name().unwrap_or("").to_string();
        if name == "mesh" && mesh.is_some() {
            return Err(Error::invalid(
                "mesh",
                "the form has two mesh files: choose one",
            ));
        }
        if name == "mesh" {
            let file = field
                .file_name()
                .map(crate::api::base_name)
                .unwrap_or_default();
            let bytes = upload::read_part(field, limit, "the mesh upload", too_large).await?;
            mesh = Some((file, bytes));
            continue;
        }
        let text = field.text().await.map_err(|e| {
            Error::BadRequest(format!(
                "the form field {name:?} is broken: {}",
                e.body_text()
            ))
        })?;
        let text = text.trim().chars().take(200).collect::<String>();
        match name.as_str() {
            "sheet" => choices.sheet = text,
            "material" => choices.material = text,
            "joint" => choices.joint = text,
            "fit_size" => choices.fit_size = text,
            "detail" => choices.detail = text,
            "ribs_x" => choices.ribs[0] = text,
            "ribs_y" => choices.ribs[1] = text,
            "ribs_z" => choices.ribs[2] = text,
            "from_job" => choices.from_job = text,
            _ => {}
        }
    }
    Ok(mesh)
}
