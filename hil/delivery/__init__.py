"""Real time: the delivery workers that write each emission at its device time, their wire and their
writers, the wait and the scheduler settings (SCHED_FIFO, the fair-scheduler slice)."""
