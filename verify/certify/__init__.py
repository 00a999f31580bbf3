"""Certification: branch and bound over parameter boxes (:mod:`verify.certify.search`) with
the interval proof kernel (:mod:`verify.certify.kernel`), certificates a checker re-proves
(:mod:`verify.certify.certificate`) and a numeric spot check of them."""

from verify.certify.certificate import Certificate, CheckReport, check
from verify.certify.search import certify

__all__ = ["Certificate", "CheckReport", "certify", "check"]
