/* The floor of a control loop in C: what bench/floor.py's loop costs without an interpreter.

   Usage: floor RATE_HZ SECONDS MODE   (MODE 0: sleep, drain, send; 1: sleep only)
   Prints the CPU time per cycle [us] of the loop's process (the peer it talks to is a child of its own).
   Each cycle: clock_nanosleep to the next absolute deadline; recv() with MSG_DONTWAIT until EAGAIN; one sendto()
   of 60 bytes to the peer, which sends one 60-byte datagram per period as an autopilot's telemetry would. */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static double cpu_seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static void add_ns(struct timespec *t, long ns) {
    t->tv_nsec += ns;
    while (t->tv_nsec >= 1000000000L) {
        t->tv_nsec -= 1000000000L;
        t->tv_sec++;
    }
}

static int bound_socket(struct sockaddr_in *addr) {
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    socklen_t len = sizeof *addr;
    memset(addr, 0, sizeof *addr);
    addr->sin_family = AF_INET;
    addr->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd < 0 || bind(fd, (struct sockaddr *)addr, sizeof *addr) != 0 ||
        getsockname(fd, (struct sockaddr *)addr, &len) != 0) {
        perror("socket");
        exit(1);
    }
    return fd;
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s RATE_HZ SECONDS MODE\n", argv[0]);
        return 2;
    }
    double rate = atof(argv[1]), seconds = atof(argv[2]);
    int sleep_only = atoi(argv[3]) == 1;
    long period_ns = (long)(1e9 / rate), cycles = (long)(rate * seconds);
    struct sockaddr_in self_addr, peer_addr;
    int self_fd = bound_socket(&self_addr), peer_fd = bound_socket(&peer_addr);
    char buf[2048];
    memset(buf, 1, sizeof buf);
    struct timespec t;
    pid_t pid = fork();
    if (pid == 0) { /* the peer: one datagram per period, answers drained */
        clock_gettime(CLOCK_MONOTONIC, &t);
        for (long i = 0; i < cycles + (long)(rate / 2); i++) {
            add_ns(&t, period_ns);
            clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, NULL);
            sendto(peer_fd, buf, 60, 0, (struct sockaddr *)&self_addr, sizeof self_addr);
            while (recv(peer_fd, buf, sizeof buf, MSG_DONTWAIT) > 0) {
            }
        }
        _exit(0);
    }
    clock_gettime(CLOCK_MONOTONIC, &t);
    double c0 = cpu_seconds();
    for (long i = 0; i < cycles; i++) {
        add_ns(&t, period_ns);
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, NULL);
        if (!sleep_only) {
            while (recv(self_fd, buf, sizeof buf, MSG_DONTWAIT) > 0) {
            }
            sendto(self_fd, buf, 60, 0, (struct sockaddr *)&peer_addr, sizeof peer_addr);
        }
    }
    printf("%.2f\n", 1e6 * (cpu_seconds() - c0) / (double)cycles);
    waitpid(pid, NULL, 0);
    return 0;
}
