//! The Silhouette models: USB ids, command family, tool holders and the ranges each model accepts.
//!
//! Facts from `shared/docs/gpgl.md` §1.1 and §5. A model is found by its USB product id first; the `FG` reply
//! (model name and firmware) confirms the family.

/// Graphtec's USB vendor id.
pub const VENDOR_GRAPHTEC: u16 = 0x0B4D;
/// The vendor id of the Cameo 5 Alpha models.
pub const VENDOR_SILHOUETTE: u16 = 0x3844;

/// Units per millimetre: 1 SU = 0.05 mm.
pub const SU_PER_MM: f64 = 20.0;

/// Which command set a model speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// Older than Cameo 3 (Craft Robo, SD, Cameo 1/2, Portrait 1/2): no tool-holder parameters, `FW` media.
    Legacy,
    /// Cameo 3: two holders, speed 1–10, `TC` query.
    Cameo3,
    /// Cameo 4 line (Cameo 4/4 Plus/4 Pro, 5, 5 Plus, 5 Alpha, Pro MK II, Portrait 3/4): speed 1–30, `TJ`, two `FX`.
    Cameo4,
}

/// A mat the model can load: its `TG` number and size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mat {
    /// The `TG` code.
    pub code: u32,
    /// Width (across the carriage, x) in mm.
    pub width_mm: f64,
    /// Length (feed direction, y) in mm.
    pub height_mm: f64,
}

const MAT_12X12: Mat = Mat {
    code: 1,
    width_mm: 304.8,
    height_mm: 304.8,
};
const MAT_12X24: Mat = Mat {
    code: 2,
    width_mm: 304.8,
    height_mm: 609.6,
};
const MAT_8X12: Mat = Mat {
    code: 3,
    width_mm: 203.2,
    height_mm: 304.8,
};
const MAT_85X12: Mat = Mat {
    code: 11,
    width_mm: 215.9,
    height_mm: 304.8,
};
const MAT_15X15: Mat = Mat {
    code: 8,
    width_mm: 381.0,
    height_mm: 381.0,
};
const MAT_24X24: Mat = Mat {
    code: 9,
    width_mm: 609.6,
    height_mm: 609.6,
};

/// One Silhouette model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// The name used on the command line (`cameo4`, `portrait3`, ...).
    pub name: &'static str,
    /// The name people know.
    pub display: &'static str,
    /// USB vendor id.
    pub vendor: u16,
    /// USB product id.
    pub product: u16,
    /// Command family.
    pub family: Family,
    /// Tool holders (1 or 2).
    pub holders: u32,
    /// Largest speed value (`!`).
    pub max_speed: u32,
    /// Largest force value (`FX`).
    pub max_force: u32,
    /// Cutting width in mm (x, across the carriage).
    pub width_mm: f64,
    /// Longest cut without a mat in mm (y, the feed direction).
    pub max_length_mm: f64,
    /// Mats the model loads, smallest first.
    pub mats: &'static [Mat],
}

impl Model {
    /// Whether this model takes `J` and holder numbers (Cameo 3 and later, not on legacy models).
    pub fn has_holder_params(&self) -> bool {
        self.family != Family::Legacy
    }

    /// Whether this model has an AutoBlade in holder 1 (`TF`).
    pub fn has_autoblade(&self) -> bool {
        self.family != Family::Legacy
    }

    /// Whether this model is sent `J` (not legacy models, not the one-holder Portrait 3/4).
    pub fn sends_j(&self) -> bool {
        self.has_holder_params() && self.holders >= 2
    }

    /// The hardware limits in SU: `[y, x]` (feed length, width).
    pub fn limits_su(&self) -> [i64; 2] {
        [
            (self.max_length_mm * SU_PER_MM).round() as i64,
            (self.width_mm * SU_PER_MM).round() as i64,
        ]
    }

    /// The smallest mat that holds a sheet of `width × height` mm, or `None` to cut without a mat.
    pub fn mat_for(&self, width_mm: f64, height_mm: f64) -> Option<Mat> {
        const SLACK: f64 = 0.01;
        self.mats
            .iter()
            .copied()
            .find(|m| width_mm <= m.width_mm + SLACK && height_mm <= m.height_mm + SLACK)
    }
}

const fn model(
    name: &'static str,
    display: &'static str,
    vendor: u16,
    product: u16,
    family: Family,
    width_mm: f64,
    mats: &'static [Mat],
) -> Model {
    let (holders, max_speed) = match family {
        Family::Legacy => (1, 10),
        Family::Cameo3 => (2, 10),
        Family::Cameo4 => (2, 30),
    };
    Model {
        name,
        display,
        vendor,
        product,
        family,
        holders,
        max_speed,
        max_force: 33,
        width_mm,
        max_length_mm: 3000.0,
        mats,
    }
}

const CAMEO_MATS: &[Mat] = &[MAT_12X12, MAT_12X24];
const PLUS_MATS: &[Mat] = &[MAT_12X12, MAT_15X15, MAT_12X24];
const PRO_MATS: &[Mat] = &[MAT_12X12, MAT_12X24, MAT_24X24];
const PORTRAIT_MATS: &[Mat] = &[MAT_8X12];
const PORTRAIT3_MATS: &[Mat] = &[MAT_8X12, MAT_85X12];
const G: u16 = VENDOR_GRAPHTEC;

/// Every model FoldMold knows, by product id (gpgl.md §1.1).
pub const MODELS: &[Model] = &[
    model(
        "craftrobo-cc200",
        "Craft Robo CC200-20",
        G,
        0x110A,
        Family::Legacy,
        203.2,
        PORTRAIT_MATS,
    ),
    model(
        "craftrobo-cc300",
        "Craft Robo CC300-20",
        G,
        0x111A,
        Family::Legacy,
        203.2,
        PORTRAIT_MATS,
    ),
    model(
        "sd1",
        "Silhouette SD 1",
        G,
        0x111C,
        Family::Legacy,
        203.2,
        PORTRAIT_MATS,
    ),
    model(
        "sd2",
        "Silhouette SD 2",
        G,
        0x111D,
        Family::Legacy,
        203.2,
        PORTRAIT_MATS,
    ),
    model(
        "cameo",
        "Silhouette Cameo",
        G,
        0x1121,
        Family::Legacy,
        304.8,
        CAMEO_MATS,
    ),
    model(
        "cameo2",
        "Silhouette Cameo 2",
        G,
        0x112B,
        Family::Legacy,
        304.8,
        CAMEO_MATS,
    ),
    model(
        "cameo3",
        "Silhouette Cameo 3",
        G,
        0x112F,
        Family::Cameo3,
        304.8,
        CAMEO_MATS,
    ),
    model(
        "cameo4",
        "Silhouette Cameo 4",
        G,
        0x1137,
        Family::Cameo4,
        304.8,
        CAMEO_MATS,
    ),
    model(
        "cameo4-plus",
        "Silhouette Cameo 4 Plus",
        G,
        0x1138,
        Family::Cameo4,
        381.0,
        PLUS_MATS,
    ),
    model(
        "cameo4-pro",
        "Silhouette Cameo 4 Pro",
        G,
        0x1139,
        Family::Cameo4,
        609.6,
        PRO_MATS,
    ),
    model(
        "cameo5",
        "Silhouette Cameo 5",
        G,
        0x1140,
        Family::Cameo4,
        304.8,
        CAMEO_MATS,
    ),
    model(
        "cameo5-plus",
        "Silhouette Cameo 5 Plus",
        G,
        0x1141,
        Family::Cameo4,
        381.0,
        PLUS_MATS,
    ),
    model(
        "cameo-pro-mk2",
        "Silhouette Cameo Pro MK II",
        G,
        0x1146,
        Family::Cameo4,
        609.6,
        PRO_MATS,
    ),
    Model {
        max_force: 40,
        ..model(
            "cameo5-alpha",
            "Silhouette Cameo 5 Alpha",
            VENDOR_SILHOUETTE,
            0x0001,
            Family::Cameo4,
            304.8,
            CAMEO_MATS,
        )
    },
    Model {
        max_force: 40,
        ..model(
            "cameo5-alpha-plus",
            "Silhouette Cameo 5 Alpha Plus",
            VENDOR_SILHOUETTE,
            0x0002,
            Family::Cameo4,
            381.0,
            PLUS_MATS,
        )
    },
    model(
        "portrait",
        "Silhouette Portrait",
        G,
        0x1123,
        Family::Legacy,
        203.2,
        PORTRAIT_MATS,
    ),
    model(
        "portrait2",
        "Silhouette Portrait 2",
        G,
        0x1132,
        Family::Legacy,
        203.2,
        PORTRAIT_MATS,
    ),
    Model {
        holders: 1,
        ..model(
            "portrait3",
            "Silhouette Portrait 3",
            G,
            0x113A,
            Family::Cameo4,
            215.9,
            PORTRAIT3_MATS,
        )
    },
    Model {
        holders: 1,
        ..model(
            "portrait4",
            "Silhouette Portrait 4",
            G,
            0x113F,
            Family::Cameo4,
            215.9,
            PORTRAIT3_MATS,
        )
    },
];

/// The model with this USB vendor and product id.
pub fn by_usb_id(vendor: u16, product: u16) -> Option<&'static Model> {
    MODELS
        .iter()
        .find(|m| m.vendor == vendor && m.product == product)
}

/// The model with this command-line name (`cameo4`, `portrait3`, ...), ignoring case.
pub fn by_name(name: &str) -> Option<&'static Model> {
    MODELS
        .iter()
        .find(|m| m.name.eq_ignore_ascii_case(name.trim()))
}

/// The names of every model, for error messages.
pub fn names() -> Vec<&'static str> {
    MODELS.iter().map(|m| m.name).collect()
}

/// What an `FG` reply says: the model text and firmware version, e.g. `CAMEO 3 V1.60`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Firmware {
    /// The model part, upper case, e.g. `CAMEO 3`, `SILHOUETTE`, `CAMEO 5 ALPHA PLUS`.
    pub model: String,
    /// The version, e.g. `1.60`, when given.
    pub version: Option<String>,
}

impl Firmware {
    /// Parses an `FG` reply (with or without its ETX and padding). `None` when it holds no printable text.
    pub fn parse(reply: &[u8]) -> Option<Firmware> {
        let text: String = reply
            .iter()
            .take_while(|&&b| b != 0x03)
            .map(|&b| b as char)
            .collect();
        let text = text.trim();
        if text.is_empty() || !text.chars().all(|c| c.is_ascii_graphic() || c == ' ') {
            return None;
        }
        let upper = text.to_ascii_uppercase();
        let mut words: Vec<&str> = upper.split_whitespace().collect();
        let version = match words.last() {
            Some(w)
                if w.starts_with('V')
                    && w[1..].chars().next().is_some_and(|c| c.is_ascii_digit()) =>
            {
                let v = w[1..].to_string();
                words.pop();
                Some(v)
            }
            _ => None,
        };
        Some(Firmware {
            model: words.join(" "),
            version,
        })
    }

    /// The family the firmware's model text names, when it is clear: `CAMEO 3` → Cameo 3; `CAMEO 4`, `CAMEO 5`,
    /// `CAMEO PRO`, `PORTRAIT 3/4` → Cameo 4 line; `CAMEO`, `CAMEO 2`, `SILHOUETTE`, `PORTRAIT`, `SD`, `CC` → legacy.
    pub fn family(&self) -> Option<Family> {
        let m = self.model.as_str();
        let after = |prefix: &str| m.strip_prefix(prefix).map(str::trim);
        if let Some(rest) = after("CAMEO") {
            return Some(match rest.split_whitespace().next() {
                None | Some("1") | Some("2") => Family::Legacy,
                Some("3") => Family::Cameo3,
                Some(_) => Family::Cameo4,
            });
        }
        if let Some(rest) = after("PORTRAIT") {
            return Some(match rest.split_whitespace().next() {
                None | Some("1") | Some("2") => Family::Legacy,
                Some(_) => Family::Cameo4,
            });
        }
        if m.starts_with("SILHOUETTE")
            || m.starts_with("SD")
            || m.starts_with("CC")
            || m.starts_with("CRAFT")
        {
            return Some(Family::Legacy);
        }
        None
    }
}

/// The text a model's `FG` reply starts with (what the mock answers), e.g. `CAMEO 3`.
pub fn fg_name(model: &Model) -> &'static str {
    match model.name {
        "cameo" => "CAMEO",
        "cameo2" => "CAMEO 2",
        "cameo3" => "CAMEO 3",
        "cameo4" => "CAMEO 4",
        "cameo4-plus" => "CAMEO 4 PLUS",
        "cameo4-pro" => "CAMEO 4 PRO",
        "cameo5" => "CAMEO 5",
        "cameo5-plus" => "CAMEO 5 PLUS",
        "cameo-pro-mk2" => "CAMEO PRO MK2",
        "cameo5-alpha" => "CAMEO 5 ALPHA",
        "cameo5-alpha-plus" => "CAMEO 5 ALPHA PLUS",
        "portrait3" => "PORTRAIT 3",
        "portrait4" => "PORTRAIT 4",
        "portrait" | "portrait2" => "SILHOUETTE",
        "sd1" | "sd2" => "SILHOUETTE SD",
        _ => "CC200-20",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn product_ids_name_the_right_family_and_ranges() {
        let c3 = by_usb_id(0x0B4D, 0x112F).unwrap();
        assert_eq!(
            (c3.name, c3.family, c3.holders, c3.max_speed),
            ("cameo3", Family::Cameo3, 2, 10)
        );
        let p3 = by_usb_id(0x0B4D, 0x113A).unwrap();
        assert_eq!(
            (p3.name, p3.family, p3.holders, p3.max_speed),
            ("portrait3", Family::Cameo4, 1, 30)
        );
        assert!(!p3.sends_j());
        let alpha = by_usb_id(0x3844, 0x0002).unwrap();
        assert_eq!((alpha.name, alpha.max_force), ("cameo5-alpha-plus", 40));
        assert_eq!(by_usb_id(0x0B4D, 0x1121).unwrap().family, Family::Legacy);
        assert!(by_usb_id(0x0B4D, 0x9999).is_none());
        assert_eq!(by_name("Cameo4-Pro").unwrap().width_mm, 609.6);
        // Product ids are unique.
        for (i, a) in MODELS.iter().enumerate() {
            assert!(
                MODELS[i + 1..]
                    .iter()
                    .all(|b| (a.vendor, a.product) != (b.vendor, b.product)),
                "{}",
                a.name
            );
        }
    }

    #[test]
    fn fg_replies_parse_to_model_and_version() {
        let fw = Firmware::parse(b"CAMEO 3 V1.60    \x03").unwrap();
        assert_eq!(
            fw,
            Firmware {
                model: "CAMEO 3".into(),
                version: Some("1.60".into())
            }
        );
        assert_eq!(fw.family(), Some(Family::Cameo3));
        assert_eq!(
            Firmware::parse(b"Silhouette V1.10    \x03")
                .unwrap()
                .family(),
            Some(Family::Legacy)
        );
        assert_eq!(
            Firmware::parse(b"CAMEO V1.10\x03").unwrap().family(),
            Some(Family::Legacy)
        );
        assert_eq!(
            Firmware::parse(b"CAMEO 5 ALPHA PLUS V1.03")
                .unwrap()
                .family(),
            Some(Family::Cameo4)
        );
        assert_eq!(
            Firmware::parse(b"PORTRAIT 3 V1.00\x03").unwrap().family(),
            Some(Family::Cameo4)
        );
        assert_eq!(Firmware::parse(b"   \x03"), None);
        assert_eq!(Firmware::parse(b"\xff\xfe\x03"), None);
        for m in MODELS {
            let fw = Firmware::parse(format!("{} V1.00", fg_name(m)).as_bytes()).unwrap();
            assert_eq!(fw.family(), Some(m.family), "{}", m.name);
        }
    }

    #[test]
    fn smallest_mat_that_holds_the_sheet() {
        let c4 = by_name("cameo4").unwrap();
        assert_eq!(c4.mat_for(304.8, 304.8).map(|m| m.code), Some(1));
        assert_eq!(c4.mat_for(300.0, 400.0).map(|m| m.code), Some(2));
        assert_eq!(c4.mat_for(300.0, 1000.0), None);
        assert_eq!(
            by_name("portrait3")
                .unwrap()
                .mat_for(210.0, 297.0)
                .map(|m| m.code),
            Some(11)
        );
        assert_eq!(
            by_name("portrait3")
                .unwrap()
                .mat_for(200.0, 297.0)
                .map(|m| m.code),
            Some(3)
        );
        assert_eq!(by_name("portrait2").unwrap().mat_for(210.0, 297.0), None);
    }
}
