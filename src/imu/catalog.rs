//! SisFall's subjects, activity codes and trial file names (the paper's Table "SisFall Dataset
//! Labels and Activity Descriptions", after the dataset's `Readme.txt`).

use serde::Serialize;
use thiserror::Error;

/// One activity of the SisFall protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Activity {
    pub code: &'static str,
    pub description: &'static str,
    /// Trials per subject in the protocol.
    pub trials: u8,
    /// Nominal duration in seconds.
    pub duration_s: u16,
}

impl Activity {
    pub fn is_fall(&self) -> bool {
        self.code.starts_with('F')
    }
    /// The binary label of Section "Dataset": falls are class 1, ADLs class 0.
    pub fn label(&self) -> u8 {
        u8::from(self.is_fall())
    }
}

const fn act(
    code: &'static str,
    description: &'static str,
    trials: u8,
    duration_s: u16,
) -> Activity {
    Activity {
        code,
        description,
        trials,
        duration_s,
    }
}

/// The paper's table of SisFall activities: 15 falls, 19 ADLs.
pub const ACTIVITIES: &[Activity] = &[
    act("F01", "Fall forward while walking caused by a slip", 5, 15),
    act("F02", "Fall backward while walking caused by a slip", 5, 15),
    act("F03", "Lateral fall while walking caused by a slip", 5, 15),
    act("F04", "Fall forward while walking caused by a trip", 5, 15),
    act("F05", "Fall forward while jogging caused by a trip", 5, 15),
    act(
        "F06",
        "Vertical fall while walking caused by fainting",
        5,
        15,
    ),
    act(
        "F07",
        "Fall while walking, using hands on a table to dampen fall, caused by fainting",
        5,
        15,
    ),
    act("F08", "Fall forward when trying to get up", 5, 15),
    act("F09", "Lateral fall when trying to get up", 5, 15),
    act("F10", "Fall forward when trying to sit down", 5, 15),
    act("F11", "Fall backward when trying to sit down", 5, 15),
    act("F12", "Lateral fall when trying to sit down", 5, 15),
    act(
        "F13",
        "Fall forward while sitting, caused by fainting or falling asleep",
        5,
        15,
    ),
    act(
        "F14",
        "Fall backward while sitting, caused by fainting or falling asleep",
        5,
        15,
    ),
    act(
        "F15",
        "Lateral fall while sitting, caused by fainting or falling asleep",
        5,
        15,
    ),
    act("D01", "Walking slowly", 1, 100),
    act("D02", "Walking quickly", 1, 100),
    act("D03", "Jogging slowly", 1, 100),
    act("D04", "Jogging quickly", 1, 100),
    act("D05", "Walking upstairs and downstairs slowly", 5, 25),
    act("D06", "Walking upstairs and downstairs quickly", 5, 25),
    act(
        "D07",
        "Slowly sit in a half-height chair, wait a moment, and get up slowly",
        5,
        12,
    ),
    act(
        "D08",
        "Quickly sit in a half-height chair, wait a moment, and get up quickly",
        5,
        12,
    ),
    act(
        "D09",
        "Slowly sit in a low-height chair, wait a moment, and get up slowly",
        5,
        12,
    ),
    act(
        "D10",
        "Quickly sit in a low-height chair, wait a moment, and get up quickly",
        5,
        12,
    ),
    act(
        "D11",
        "Sitting, trying to get up, and collapse into a chair",
        5,
        12,
    ),
    act("D12", "Sitting, lying slowly, wait, and sit again", 5, 12),
    act("D13", "Sitting, lying quickly, wait, and sit again", 5, 12),
    act(
        "D14",
        "Lying on back, turn to side, wait, then return",
        5,
        12,
    ),
    act(
        "D15",
        "Standing, slowly bending at knees, and standing up",
        5,
        12,
    ),
    act(
        "D16",
        "Standing, slowly bending without knees, and standing up",
        5,
        12,
    ),
    act(
        "D17",
        "Standing, get into a car, sit, and exit the car",
        5,
        25,
    ),
    act("D18", "Stumble while walking", 5, 12),
    act(
        "D19",
        "Gently jump without falling (e.g., reaching high)",
        5,
        12,
    ),
];

/// Looks up an activity code such as `F01` or `D19`.
pub fn activity(code: &str) -> Option<&'static Activity> {
    ACTIVITIES.iter().find(|a| a.code == code)
}

/// SisFall's two age groups: SA01–SA23 young adults, SE01–SE15 elderly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AgeGroup {
    Young,
    Elderly,
}

impl AgeGroup {
    pub fn as_str(self) -> &'static str {
        match self {
            AgeGroup::Young => "young",
            AgeGroup::Elderly => "elderly",
        }
    }
}

/// The age group of a SisFall subject id, or `None` if the id is not one of the 38 subjects.
pub fn subject_age_group(subject: &str) -> Option<AgeGroup> {
    let b = subject.as_bytes();
    if b.len() != 4 || b[0] != b'S' || !b[2].is_ascii_digit() || !b[3].is_ascii_digit() {
        return None;
    }
    let n = (b[2] - b'0') * 10 + (b[3] - b'0');
    match b[1] {
        b'A' if (1..=23).contains(&n) => Some(AgeGroup::Young),
        b'E' if (1..=15).contains(&n) => Some(AgeGroup::Elderly),
        _ => None,
    }
}

/// A trial named `<activity>_<subject>_R<nn>.txt`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrialName {
    pub activity: &'static Activity,
    pub subject: String,
    pub age_group: AgeGroup,
    /// `R01`…
    pub trial: String,
}

#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum NameError {
    #[error("file name {0:?} is not <activity>_<subject>_R<nn>.txt")]
    Pattern(String),
    #[error("unknown activity code {0:?} (SisFall has F01-F15 and D01-D19)")]
    UnknownActivity(String),
    #[error("unknown subject {0:?} (SisFall has SA01-SA23 and SE01-SE15)")]
    UnknownSubject(String),
}

/// Parses a SisFall trial file name.
pub fn parse_trial_name(file_name: &str) -> Result<TrialName, NameError> {
    let pattern = || NameError::Pattern(file_name.to_string());
    let stem = file_name.strip_suffix(".txt").ok_or_else(pattern)?;
    let mut parts = stem.split('_');
    let (Some(code), Some(subject), Some(trial), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(pattern());
    };
    let trial_ok = trial.len() >= 2
        && trial.starts_with('R')
        && trial[1..].bytes().all(|b| b.is_ascii_digit());
    if !trial_ok {
        return Err(pattern());
    }
    let activity = activity(code).ok_or_else(|| NameError::UnknownActivity(code.to_string()))?;
    let age_group =
        subject_age_group(subject).ok_or_else(|| NameError::UnknownSubject(subject.to_string()))?;
    Ok(TrialName {
        activity,
        subject: subject.to_string(),
        age_group,
        trial: trial.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_15_falls_and_19_adls() {
        assert_eq!(ACTIVITIES.iter().filter(|a| a.is_fall()).count(), 15);
        assert_eq!(ACTIVITIES.iter().filter(|a| !a.is_fall()).count(), 19);
        assert_eq!(activity("D07").unwrap().duration_s, 12);
        assert_eq!(activity("F05").unwrap().label(), 1);
        assert_eq!(activity("D01").unwrap().label(), 0);
    }

    #[test]
    fn names_parse_and_bad_names_are_named() {
        let t = parse_trial_name("F07_SE06_R03.txt").unwrap();
        assert_eq!(t.activity.code, "F07");
        assert_eq!(t.subject, "SE06");
        assert_eq!(t.age_group, AgeGroup::Elderly);
        assert_eq!(t.trial, "R03");
        assert_eq!(
            parse_trial_name("F16_SA01_R01.txt"),
            Err(NameError::UnknownActivity("F16".into()))
        );
        assert_eq!(
            parse_trial_name("D01_SA24_R01.txt"),
            Err(NameError::UnknownSubject("SA24".into()))
        );
        assert!(matches!(
            parse_trial_name("D01_SA01.txt"),
            Err(NameError::Pattern(_))
        ));
        assert_eq!(subject_age_group("SE15"), Some(AgeGroup::Elderly));
        assert_eq!(subject_age_group("SE16"), None);
        assert_eq!(subject_age_group("SA00"), None);
    }
}
