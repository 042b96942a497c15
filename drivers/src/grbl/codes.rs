//! What GRBL 1.1's `error:N` and `ALARM:N` codes mean, in plain words (numbers from Grbl 1.1h's code tables).

/// The meaning of `error:N`, or a generic text for a code this table does not know.
pub fn error_meaning(code: u16) -> &'static str {
    match code {
        1 => "a G-code word has no letter in front of its value",
        2 => "a number in the line is malformed or missing",
        3 => "the `$` system command is not recognised or supported",
        4 => "a value that must be positive is negative",
        5 => "homing is not enabled in the settings ($22)",
        6 => "the step pulse time must be at least 3 microseconds",
        7 => "reading the settings from EEPROM failed; the defaults were restored",
        8 => "this `$` command needs the machine idle",
        9 => "G-code is locked during an alarm or a jog",
        10 => "soft limits need homing to be enabled",
        11 => "the line is longer than the 80-character line buffer",
        12 => "the step rate of this setting is above 30 kHz",
        13 => "the safety door was detected as open",
        14 => "a startup line exceeds the EEPROM line length",
        15 => "the jog target exceeds the machine travel",
        16 => "the jog command has no `=` or contains forbidden G-code",
        17 => "laser mode needs PWM output on the spindle pin",
        20 => "an unsupported or invalid G-code command",
        21 => "more than one command of the same modal group in a line",
        22 => "the feed rate is not set or is zero",
        23 => "a G-code command needs an integer value",
        24 => "two commands in one line both need the axis words",
        25 => "a G-code word is repeated in the line",
        26 => "a command needs axis words and the line has none",
        27 => "the line number is out of range",
        28 => "a command is missing a required value word",
        29 => "G59.x work coordinate systems are not supported",
        30 => "G53 is only allowed with G0 or G1",
        31 => "the line has axis words that no command uses",
        32 => "G2/G3 arcs need at least one in-plane axis word",
        33 => "the motion command has an invalid target",
        34 => "the arc radius is invalid",
        35 => "G2/G3 arcs need at least one in-plane offset word",
        36 => "the line has value words that no command uses",
        37 => "G43.1 tool length offset is not on the configured axis",
        38 => "the tool number is above the supported maximum",
        _ => "an error code this driver does not know (see the controller's documentation)",
    }
}

/// The meaning of `ALARM:N`, or a generic text for a code this table does not know.
pub fn alarm_meaning(code: u16) -> &'static str {
    match code {
        1 => "hard limit: a limit switch was triggered while moving; the position is lost, home again ($H)",
        2 => "soft limit: a move would leave the machine travel ($130/$131); reset, then unlock ($X) or home ($H)",
        3 => "reset while moving: the position may be lost; home ($H) or unlock ($X)",
        4 => "probe fail: the probe was not in its expected state before the cycle",
        5 => "probe fail: the probe did not touch within the travel",
        6 => "homing fail: the cycle was reset",
        7 => "homing fail: the safety door opened during homing",
        8 => "homing fail: pull-off did not clear the limit switch",
        9 => "homing fail: no limit switch found within the search distance",
        10 => "homing fail: the second switch of a dual axis was not found",
        _ => "an alarm code this driver does not know (see the controller's documentation)",
    }
}

/// Whether an alarm needs a soft reset before the controller answers anything again (hard and soft limits).
pub fn alarm_is_critical(code: u16) -> bool {
    matches!(code, 1 | 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_codes_have_their_own_meaning() {
        assert!(error_meaning(24).contains("axis words"));
        assert!(error_meaning(22).contains("feed rate"));
        assert!(alarm_meaning(2).contains("soft limit"));
        assert!(error_meaning(99).contains("does not know"));
        assert!(alarm_is_critical(1) && alarm_is_critical(2) && !alarm_is_critical(3));
    }
}
