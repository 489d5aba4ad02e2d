//! Classifier metrics with +1 (boundary, free) as the positive class (docs/CONCEPTS.md).
//! CV selection here and the report stage both use them.

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

/// Counts of a binary classifier with +1 (boundary, free) as the positive class. A false
/// positive is a collided pair called free: the dangerous error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Confusion {
    pub tp: u64,
    pub fp: u64,
    pub tn: u64,
    #[serde(rename = "fn")]
    pub fn_: u64,
}

impl Confusion {
    /// Adds one prediction for a pair whose true label is `label` (-1 or +1).
    #[inline]
    pub fn add(&mut self, label: i8, predicted_free: bool) {
        match (label > 0, predicted_free) {
            (true, true) => self.tp += 1,
            (true, false) => self.fn_ += 1,
            (false, true) => self.fp += 1,
            (false, false) => self.tn += 1,
        }
    }

    pub fn total(&self) -> u64 {
        self.tp + self.fp + self.tn + self.fn_
    }

    /// TP / (TP + FN); NaN without positives.
    pub fn tpr(&self) -> f64 {
        ratio(self.tp, self.tp + self.fn_)
    }

    /// FP / (FP + TN); NaN without negatives.
    pub fn fpr(&self) -> f64 {
        ratio(self.fp, self.fp + self.tn)
    }

    /// (TP + TN) / all.
    pub fn acc(&self) -> f64 {
        ratio(self.tp + self.tn, self.total())
    }

    /// 2 TP / (2 TP + FP + FN).
    pub fn f1(&self) -> f64 {
        ratio(2 * self.tp, 2 * self.tp + self.fp + self.fn_)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_hand_built_confusion_matrices() {
        let c = Confusion {
            tp: 90,
            fn_: 10,
            fp: 5,
            tn: 95,
        };
        assert_eq!(c.tpr(), 0.9);
        assert_eq!(c.fpr(), 0.05);
        assert_eq!(c.acc(), 185.0 / 200.0);
        assert_eq!(c.f1(), 180.0 / 195.0);
        // A perfect classifier, and one that calls everything free.
        let perfect = Confusion {
            tp: 3,
            fn_: 0,
            fp: 0,
            tn: 4,
        };
        assert_eq!(
            (perfect.tpr(), perfect.fpr(), perfect.f1()),
            (1.0, 0.0, 1.0)
        );
        let all_free = Confusion {
            tp: 3,
            fn_: 0,
            fp: 4,
            tn: 0,
        };
        assert_eq!((all_free.tpr(), all_free.fpr()), (1.0, 1.0));
        assert!(Confusion::default().fpr().is_nan());
    }

    #[test]
    fn add_counts_the_dangerous_error_as_false_positive() {
        let mut c = Confusion::default();
        c.add(-1, true);
        c.add(-1, false);
        c.add(1, true);
        c.add(1, false);
        assert_eq!((c.fp, c.tn, c.tp, c.fn_), (1, 1, 1, 1));
    }
}
